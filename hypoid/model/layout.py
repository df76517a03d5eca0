"""The flat parameter array the kernels take: its layout, in one place.

Pure Python (no numba), so that the model layer can pack a case without compiling anything;
:mod:`hypoid.numerics.equation` reads the same constants inside the jitted code.

    [zeta, tp, eta, coast_ratio, damping_model, H,
     lambda_p: a_1, phi_1, ..., a_H, phi_H,
     lambda_g: ..., k: ..., e: ...]
"""
from __future__ import annotations

ZETA, TP, ETA, COAST_RATIO, DAMPING_MODEL, NHARM = range(6)
HEADER = 6
QUANTITIES = ("lambda_p", "lambda_g", "k", "e")
Q_LAMBDA_P, Q_LAMBDA_G, Q_K, Q_E = range(4)
#: Damping models: the paper's proportional damping acting only in contact, or a viscous
#: damper 2 zeta p' acting always (Kahraman & Singh's spur-gear form; meant for L = 1, where
#: the identity mean(L Fd) = Fs still holds exactly).
CONTACT_ONLY, VISCOUS = 0.0, 1.0
DAMPING_MODELS = {"contact": CONTACT_ONLY, "viscous": VISCOUS}
PARAM_LAYOUT = ("zeta", "tp", "eta", "coast_ratio", "damping_model", "nharm") + tuple(
    f"{q}[a_n, phi_n for n=1..H]" for q in QUANTITIES
)

def harmonic_offset(quantity: int, n: int, nharm: int) -> int:
    """Index of ``a_n`` of ``quantity`` (``n`` from 1) in the parameter array; ``phi_n`` follows."""
    return HEADER + quantity * 2 * nharm + 2 * (n - 1)
