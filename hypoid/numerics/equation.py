"""The dimensionless NLTV hypoid equation: the one place it is written down.

    p'' + L(t) k_r(t) [2 zeta g(p, p') + f(p)] = Tp lambda_p(t) + eta Tp lambda_g(t) - e''(t)

with L = (lambda_p^2 + eta lambda_g^2) / (1 + eta), the backlash dead zone f, the contact-only
damping g, and k_r = k on the drive side, rho * k on the coast (back) side (rho = 1 in the paper).
A viscous damping model (``damping_model = 1``: p'' + 2 zeta p' + L k_r f(p) = ...) serves
spur/helical pairs as in Kahraman & Singh (1991).
Every stepper, the event locator, the shooting code and the force output call the jitted
functions below; nothing else evaluates the coefficients or the mesh force.

Parameters reach the kernels as one flat float64 array (see :mod:`hypoid.model.layout`):

    [zeta, tp, eta, coast_ratio, damping_model, H,
     lambda_p: a_1, phi_1, ..., a_H, phi_H,
     lambda_g: ..., k: ..., e: ...]

``H`` is the number of harmonics stored per quantity (unused ones are zero); phases are in
radians.  Inside one contact regime (``r`` = +1 drive contact, 0 free flight, -1 back contact)
the equation is linear in the state ``(p, v)``, which the fixed-step kernel exploits.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.model.layout import COAST_RATIO, DAMPING_MODEL, ETA, HEADER, NHARM, TP, VISCOUS, ZETA  # noqa: F401


@njit(cache=True, nogil=True)
def harmonic_series(prm, first, nh, w, t, mean):
    """``mean + sum_n a_n cos(n w t + phi_n)`` of the quantity whose ``a_1`` is at ``first``, its
    rate, and minus its second derivative (``e''`` enters the equation with that sign)."""
    v = mean
    dv = 0.0
    dd_neg = 0.0
    for n in range(1, nh + 1):
        i = first + 2 * (n - 1)
        a = prm[i]
        if a != 0.0:
            nw = n * w
            arg = nw * t + prm[i + 1]
            c = np.cos(arg)
            v += a * c
            dv -= a * nw * np.sin(arg)
            dd_neg += a * nw * nw * c
    return v, dv, dd_neg


@njit(cache=True, nogil=True)
def coefficients(t, w, prm):
    """Time-varying coefficients at dimensionless time ``t`` and mesh frequency ``w``.

    Returns ``(c, F, k, dk, L, dL)``: stiffness factor ``c = L k``, right-hand side
    ``F = Tp lambda_p + eta Tp lambda_g - e''``, mesh stiffness ``k`` and its rate ``dk``, and the
    radius factor ``L`` with its rate ``dL``.
    """
    eta = prm[ETA]
    tp = prm[TP]
    nh = int(prm[NHARM])
    stride = 2 * nh  # the four quantities' harmonics follow each other (hypoid.model.layout)
    lp, dlp, _ = harmonic_series(prm, HEADER, nh, w, t, 1.0)
    lg, dlg, _ = harmonic_series(prm, HEADER + stride, nh, w, t, 1.0)
    k, dk, _ = harmonic_series(prm, HEADER + 2 * stride, nh, w, t, 1.0)
    _, _, e_dd_neg = harmonic_series(prm, HEADER + 3 * stride, nh, w, t, 0.0)
    L = (lp * lp + eta * lg * lg) / (1.0 + eta)
    dL = 2.0 * (lp * dlp + eta * lg * dlg) / (1.0 + eta)
    F = tp * lp + eta * tp * lg + e_dd_neg
    return L * k, F, k, dk, L, dL


@njit(cache=True, nogil=True)
def regime_of(p):
    """Contact regime of displacement ``p``: +1 drive side, -1 back side, 0 inside the gap."""
    if p >= 1.0:
        return 1
    if p <= -1.0:
        return -1
    return 0


@njit(cache=True, nogil=True)
def side_stiffness(r, prm):
    """Stiffness ratio of the flank in contact: 1 on the drive side, ``coast_ratio`` on the back."""
    return prm[COAST_RATIO] if r < 0 else 1.0


@njit(cache=True, nogil=True)
def acceleration(p, v, r, c, F, prm):
    """p'' in regime ``r`` given the coefficients ``c = L k`` and ``F``."""
    if prm[DAMPING_MODEL] == VISCOUS:
        a = F - 2.0 * prm[ZETA] * v
        return a if r == 0 else a - c * side_stiffness(r, prm) * (p - r)
    if r == 0:
        return F
    return F - c * side_stiffness(r, prm) * (2.0 * prm[ZETA] * v + p - r)


@njit(cache=True, nogil=True)
def mesh_force(p, v, r, k, prm):
    """Dynamic mesh force Fd = k [2 zeta g(p, p') + f(p)] in regime ``r``.

    Viscous model: Fd = k f(p) + 2 zeta p' (the damper acts in and out of contact).
    """
    if prm[DAMPING_MODEL] == VISCOUS:
        fv = 2.0 * prm[ZETA] * v
        return fv if r == 0 else fv + k * side_stiffness(r, prm) * (p - r)
    if r == 0:
        return 0.0
    return k * side_stiffness(r, prm) * (2.0 * prm[ZETA] * v + p - r)


@njit(cache=True, nogil=True)
def mesh_force_rate(p, v, a, r, k, dk, prm):
    """dFd/dt in regime ``r`` (``a`` is p''); used by the 4th-order quadrature of Fd."""
    z2 = 2.0 * prm[ZETA]
    if prm[DAMPING_MODEL] == VISCOUS:
        return z2 * a if r == 0 else z2 * a + side_stiffness(r, prm) * (dk * (p - r) + k * v)
    if r == 0:
        return 0.0
    return side_stiffness(r, prm) * (dk * (z2 * v + p - r) + k * (z2 * a + v))


COEF_C, COEF_F, COEF_K, COEF_DK, COEF_L, COEF_DL = range(6)
NCOEF = 6
#: Augmented state: p, v and the running integrals of Fd, (Fd - shift)^2 and L Fd.
NSTATE = 5


@njit(cache=True, nogil=True)
def coefficient_row(t, w, prm, out):
    """Store :func:`coefficients` at time ``t`` in ``out[0:6]`` (order ``c, F, k, dk, L, dL``)."""
    c, F, k, dk, L, dL = coefficients(t, w, prm)
    out[COEF_C] = c
    out[COEF_F] = F
    out[COEF_K] = k
    out[COEF_DK] = dk
    out[COEF_L] = L
    out[COEF_DL] = dL


@njit(cache=True, nogil=True)
def derivatives(cf, y, r, prm, shift, out):
    """Right-hand side of the augmented state in regime ``r`` from a coefficient row ``cf``.

    ``y = (p, v, int Fd, int (Fd - shift)^2, int L Fd)``: the integrals give time averages of
    the mesh force that converge at the integrator's order, even though Fd jumps at p = +-1.
    """
    p = y[0]
    v = y[1]
    fd = mesh_force(p, v, r, cf[COEF_K], prm)
    out[0] = v
    out[1] = acceleration(p, v, r, cf[COEF_C], cf[COEF_F], prm)
    out[2] = fd
    out[3] = (fd - shift) * (fd - shift)
    out[4] = cf[COEF_L] * fd


def static_state(prm: np.ndarray) -> np.ndarray:
    """Static deflection under the mean load: p = 1 + Fs (mean stiffness factor 1), p' = 0."""
    fs = (1.0 + prm[ETA]) * prm[TP]
    return np.array([1.0 + fs, 0.0])
