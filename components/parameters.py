"""The dashboard's inputs as one ``param.Parameterized`` object.

Everything a view depends on — the load case, the mesh harmonics, the frequency grid and the
solver — lives here, so the URL can be synced with it (``pn.state.location.sync``) and a run
is keyed by :meth:`SweepParameters.key`.  Phases are kept in multiples of pi, as Table 2 of the
paper prints them; :meth:`SweepParameters.case` converts to the engine's radians.
"""
from __future__ import annotations

import math

import numpy as np
import param

import hypoid
from hypoid.model import QUANTITY_INFO

QUANTITIES = ("lambda_p", "lambda_g", "k", "e")
#: The paper's symbols, for labels.
SYMBOLS = {"lambda_p": "λp", "lambda_g": "λg", "k": "k", "e": "e"}
#: Most harmonics the controls offer per quantity (the engine accepts up to 32).
MAX_UI_HARMONICS = 4
DEFAULT_TP = 2.01
DEFAULT_ZETA = 0.04


def amp_name(q: str) -> str:
    return f"{q}_a"


def phase_name(q: str) -> str:
    return f"{q}_phi"


HARMONIC_PARAMS = tuple(n for q in QUANTITIES for n in (amp_name(q), phase_name(q)))


def table_defaults(tp: float) -> dict[str, list[float]]:
    """Harmonic amplitudes and phases (x pi) of the Table 2 mesh at load ``tp`` (PCHIP between rows)."""
    mesh = hypoid.default_table().mesh_at(tp)
    out = {}
    for q in QUANTITIES:
        s = getattr(mesh, q)
        out[amp_name(q)] = [round(float(a), 6) for a in s.amplitudes]
        out[phase_name(q)] = [round(float(p) / math.pi, 6) for p in s.phases]
    return out


class SweepParameters(param.Parameterized):
    """Inputs of one sweep. Changing ``tp`` alone reloads the mesh defaults of that load; changing
    ``tp`` together with harmonics (a shared URL) keeps the given harmonics."""

    tp = param.Number(DEFAULT_TP, bounds=(0.99, 3.27), label="Load Tp (–)",
                      doc="Dimensionless pinion torque; mesh parameters interpolated from Table 2")
    zeta = param.Number(DEFAULT_ZETA, bounds=(0.005, 0.3), label="Damping ratio ζ (–)")
    lambda_p_a = param.List([0.010], doc="λp harmonic amplitudes (–)")
    lambda_p_phi = param.List([0.22], doc="λp harmonic phases (× π rad)")
    lambda_g_a = param.List([0.009], doc="λg harmonic amplitudes (–)")
    lambda_g_phi = param.List([0.22], doc="λg harmonic phases (× π rad)")
    k_a = param.List([0.053], doc="k harmonic amplitudes (–)")
    k_phi = param.List([-0.57], doc="k harmonic phases (× π rad)")
    e_a = param.List([0.49], doc="e harmonic amplitudes (half backlash b)")
    e_phi = param.List([0.74], doc="e harmonic phases (× π rad)")
    w_min = param.Number(0.1, bounds=(0.05, 4.0), label="ω/ωn from (–)")
    w_max = param.Number(2.5, bounds=(0.05, 4.0), label="ω/ωn to (–)")
    w_step = param.Number(0.01, bounds=(0.001, 1.0), label="Resolution Δω/ωn (–)")
    method = param.Selector(default="rk4", objects=["rk4", "dopri5"], label="Integrator")

    def __init__(self, **params):
        explicit = set(params) & set(HARMONIC_PARAMS)
        super().__init__(**params)
        if not explicit:  # the class defaults are Table 2 at Tp 2.01; follow a different tp
            self.param.update(**table_defaults(self.tp))
        # registered first, so it runs before any view's watcher on the same change
        self.param.watch(self._follow_load, ["tp", *HARMONIC_PARAMS])

    def _follow_load(self, *events):
        names = {e.name for e in events}
        if "tp" in names and not names & set(HARMONIC_PARAMS):
            self.reset_mesh()

    def reset_mesh(self) -> None:
        """Mesh harmonics back to the (interpolated) Table 2 values at the current load."""
        self.param.update(**table_defaults(self.tp))

    def harmonics(self, q: str) -> tuple[list[float], list[float]]:
        return list(getattr(self, amp_name(q))), list(getattr(self, phase_name(q)))

    def set_harmonic(self, q: str, n: int, amplitude: float | None = None, phase: float | None = None) -> None:
        """Set harmonic ``n`` (0-based) of quantity ``q``; ``phase`` in multiples of pi."""
        amps, phs = self.harmonics(q)
        if amplitude is not None:
            amps[n] = float(amplitude)
        if phase is not None:
            phs[n] = float(phase)
        self.param.update(**{amp_name(q): amps, phase_name(q): phs})

    def add_harmonic(self, q: str) -> None:
        amps, phs = self.harmonics(q)
        if len(amps) < MAX_UI_HARMONICS:
            self.param.update(**{amp_name(q): amps + [0.0], phase_name(q): phs + [0.0]})

    def remove_harmonic(self, q: str) -> None:
        amps, phs = self.harmonics(q)
        if len(amps) > 1:
            self.param.update(**{amp_name(q): amps[:-1], phase_name(q): phs[:-1]})

    # -- what the engine takes ---------------------------------------------------------------
    def key(self) -> tuple:
        """Hashable identity of a run: equal keys give identical sweeps (the cache key)."""
        harm = tuple(tuple(float(x) for x in getattr(self, n)) for n in HARMONIC_PARAMS)
        return (float(self.tp), float(self.zeta), harm, float(self.w_min), float(self.w_max),
                float(self.w_step), self.method)

    def case(self) -> hypoid.LoadCase:
        """The load case: Table 2 at ``tp`` (eta from the table) with these harmonics.

        Raises :class:`hypoid.ValidationError` for values the engine rejects."""
        return case_from_key(self.key())

    def frequencies(self) -> np.ndarray:
        return hypoid.frequency_grid(self.w_min, self.w_max, self.w_step)

    def amplitude_bounds(self, q: str) -> tuple[float, float]:
        return QUANTITY_INFO[q][1]


def case_from_key(key: tuple) -> hypoid.LoadCase:
    """Build the :class:`hypoid.LoadCase` a :meth:`SweepParameters.key` describes."""
    tp, zeta, harm = key[0], key[1], key[2]
    base = hypoid.LoadCase.from_table(tp, zeta=zeta)
    over = {}
    for i, q in enumerate(QUANTITIES):
        amps, phs = harm[2 * i], harm[2 * i + 1]
        if len(amps) != len(phs):
            raise hypoid.ValidationError(f"{q}.phases", f"expected {len(amps)} phases, got {len(phs)}")
        over[q] = (list(amps), [p * math.pi for p in phs])
    return base.copy(**over)


class PointSelection(param.Parameterized):
    """The sweep point the inspector shows: a branch and a frequency (snapped to the grid)."""

    branch = param.Selector(default="up", objects=["up", "down"], label="Branch")
    w = param.Number(default=0.95, bounds=(0.05, 4.0), label="ω/ωn (–)")
