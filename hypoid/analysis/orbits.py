"""Periodic orbits by shooting: fixed points of the stroboscopic map, Floquet multipliers.

A periodic response of period ``n`` mesh cycles is a fixed point ``x = P^n(x)`` of the period map
``P`` of the sweeps' RK4 discretization (same grid ``N = steps_per_period(w, steps_per_period)``,
same located contact switches), so a stable orbit found here *is* the sweep's steady state, and
an unstable one is what the sweep would converge to if it were stable.  Newton's method uses the
exact Jacobian of that map (:mod:`hypoid.numerics.floquet`: affine step maps with the switch correction);
its eigenvalues are the Floquet multipliers.

Quick use::

    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    orbit = shoot(case, 0.95)            # start from the sweep's steady state at w = 0.95
    orbit.multipliers, orbit.stable, orbit.fd_std, orbit.newton_residuals
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.numerics.period_table import steps_per_period
from hypoid.numerics.solver_layout import ST_PERIOD
from hypoid.numerics.steady import solve_frequency
from hypoid.numerics.equation import static_state
from hypoid.numerics.floquet import iterate_map, orbit_statistics, shooting_system
from hypoid.numerics.impact import ImpactType, impact_from_mask
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.solve.settings import SolverSettings, resolve_settings

#: Newton stops when max|P^n(x) - x| <= NEWTON_TOL (1 + max|x|).
NEWTON_TOL = 1e-11
NEWTON_MAX_ITER = 30
#: A multiplier counts as on the unit circle (neither stable nor unstable) within this margin.
UNIT_MARGIN = 1e-9


class ShootingError(RuntimeError):
    """Newton's method on the period map did not converge."""


@dataclass
class PeriodicOrbit:
    """A periodic orbit of the RK4 period map at mesh frequency ``w``.

    ``x`` is the state (p, p') at the start of a mesh period (phase 0), ``n_periods`` the period
    in mesh cycles, ``monodromy`` the Jacobian of ``P^n`` at ``x``.  Force statistics are the
    engine's quadrature over the ``n_periods`` periods of the orbit.
    """

    w: float
    x: np.ndarray
    n_periods: int
    monodromy: np.ndarray
    fd_std: float
    fd_mean: float
    fd_min: float
    fd_max: float
    p_min: float
    p_max: float
    impact: ImpactType
    switches_per_period: float
    residual: float
    newton_residuals: list = field(default_factory=list)

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers (eigenvalues of the monodromy matrix), largest modulus first."""
        mu = np.linalg.eigvals(self.monodromy)
        return mu[np.argsort(-np.abs(mu), kind="stable")]

    @property
    def stable(self) -> bool:
        """Asymptotically stable: every multiplier strictly inside the unit circle."""
        return bool(np.max(np.abs(self.multipliers)) < 1.0 - UNIT_MARGIN)

    def to_dict(self) -> dict:
        """JSON-safe summary (multipliers as ``[re, im]`` pairs)."""
        return {
            "w": float(self.w), "n_periods": int(self.n_periods),
            "p0": float(self.x[0]), "v0": float(self.x[1]),
            "fd_std": float(self.fd_std), "fd_mean": float(self.fd_mean),
            "fd_min": float(self.fd_min), "fd_max": float(self.fd_max),
            "p_min": float(self.p_min), "p_max": float(self.p_max),
            "impact": self.impact.name, "stable": self.stable,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
        }


def param_array(case) -> np.ndarray:
    """The flat parameter array of a case (or an array given as one, checked to be 1-D)."""
    if isinstance(case, LoadCase):
        return case.to_array()
    a = np.asarray(case, dtype=float)
    if a.ndim != 1:
        raise ValidationError("case", "expected a LoadCase or its parameter array")
    return a


def steps_of(settings: SolverSettings | None) -> int:
    """Steps per period of the RK4 period map that shooting differentiates (rk4 settings only)."""
    s = resolve_settings(settings)
    if s.method != "rk4":
        # The monodromy is that of the fixed-step map; dopri5 sweeps are not a fixed map.
        raise ValidationError("method", "shooting uses the rk4 period map; got method 'dopri5'")
    return int(s.steps_per_period)


def _check(w: float, n_periods: int) -> tuple[float, int]:
    w = float(w)
    if not np.isfinite(w) or w <= 0.0:
        raise ValidationError("w", f"mesh frequency must be finite and > 0, got {w}")
    if int(n_periods) != n_periods or not 1 <= n_periods <= 64:
        raise ValidationError("n_periods", f"expected an integer 1..64, got {n_periods}")
    return w, int(n_periods)


def period_map(case, w: float, x, n_periods: int = 1, settings: SolverSettings | None = None):
    """``(P^n(x), J)``: the state after ``n_periods`` mesh periods and the exact Jacobian."""
    w, n_periods = _check(w, n_periods)
    n = steps_per_period(w, steps_of(settings))
    xe, J, _ = iterate_map(np.asarray(x, float).copy(), param_array(case), w, n, n_periods,
                           RK4_A, RK4_B, RK4_C)
    return xe, J


def newton_fixed_point(prm: np.ndarray, w: float, x0, n_periods: int, n_min: int,
                       tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER):
    """Newton on ``G(x) = P^n(x) - x`` with the exact monodromy; returns ``(x, J, residuals)``.

    ``residuals[k]`` is ``max|G|`` before step k (the last entry at the solution).  A step that
    does not reduce the residual is halved (up to 10 times): far from the orbit the piecewise
    map may send a full step across a contact switch structure.
    """
    x = np.asarray(x0, float).copy()
    hist = []
    res, J, _, _ = shooting_system(x, prm, w, n_min, n_periods, 0.0)
    for _ in range(max_iter + 1):
        r = float(np.max(np.abs(res)))
        hist.append(r)
        if not np.isfinite(r):
            break
        if r <= tol * (1.0 + float(np.max(np.abs(x)))):
            return x, J, hist
        try:
            dx = np.linalg.solve(J - np.eye(2), -res)
        except np.linalg.LinAlgError:
            break
        lam = 1.0
        for _ in range(11):
            xt = x + lam * dx
            rt, Jt, _, _ = shooting_system(xt, prm, w, n_min, n_periods, 0.0)
            if np.all(np.isfinite(rt)) and np.max(np.abs(rt)) < r:
                break
            lam *= 0.5
        x, res, J = xt, rt, Jt
    raise ShootingError(f"Newton on the period map did not converge at w = {w:g} "
                        f"(n = {n_periods}); residuals {['%.2e' % h for h in hist[-4:]]}")


def make_orbit(prm: np.ndarray, w: float, x, n_periods: int, n_min: int, J=None,
               residuals=None) -> PeriodicOrbit:
    """Assemble a :class:`PeriodicOrbit` (statistics from the engine) at a fixed point ``x``."""
    x = np.asarray(x, float).copy()
    if J is None:
        res, J, _, _ = shooting_system(x, prm, w, n_min, n_periods, 0.0)
    out = np.empty(10)
    orbit_statistics(x, prm, w, n_min, n_periods, out)
    return PeriodicOrbit(
        w=float(w), x=x, n_periods=n_periods, monodromy=np.array(J, float), fd_std=out[0],
        fd_mean=out[1], fd_min=out[2], fd_max=out[3], p_min=out[4], p_max=out[5],
        impact=ImpactType(int(impact_from_mask(int(out[6])))), switches_per_period=out[7],
        residual=out[9], newton_residuals=list(residuals or []))


def sweep_state(case, w: float, x0=None, settings: SolverSettings | None = None):
    """The sweep's steady state at ``w`` from ``x0`` (default: static deflection) and its period."""
    s = resolve_settings(settings)
    prm = param_array(case)
    start = static_state(prm) if x0 is None else np.asarray(x0, float)
    stats, xe, _ = solve_frequency(prm, float(w), start, s.to_array(), 0)
    return xe, int(stats[ST_PERIOD])


def shoot(case, w: float, x0=None, n_periods: int | None = None,
          settings: SolverSettings | None = None, tol: float = NEWTON_TOL,
          max_iter: int = NEWTON_MAX_ITER) -> PeriodicOrbit:
    """Periodic orbit of period ``n_periods`` mesh cycles at mesh frequency ``w``.

    Without ``x0`` the start is the sweep's steady state at ``w`` from the static deflection
    (and ``n_periods`` defaults to the period it shows); Newton then polishes it to ``tol``.
    Raises :class:`ShootingError` when Newton fails.
    """
    prm = param_array(case)
    n_min = steps_of(settings)
    if x0 is None:
        x0, found = sweep_state(prm, w, None, settings)
        if n_periods is None:
            n_periods = max(found, 1)
    n_periods = 1 if n_periods is None else n_periods
    w, n_periods = _check(w, n_periods)
    x, J, hist = newton_fixed_point(prm, w, x0, n_periods, n_min, tol, max_iter)
    return make_orbit(prm, w, x, n_periods, n_min, J, hist)
