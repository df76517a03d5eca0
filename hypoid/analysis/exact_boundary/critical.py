"""Critical values: Tp*(zeta) by continuing the cusp in zeta, zeta* at a fixed load, with the grazing values."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hypoid.analysis.continuation import compute_branches
from hypoid.analysis.exact_boundary.arclength import Arclength, tangent
from hypoid.analysis.exact_boundary.curves import Cusp, json_number
from hypoid.analysis.exact_boundary.folds import OrbitCurveSystem, continue_orbit_curve, on_curve, orbit_labels, scale_for
from hypoid.analysis.exact_boundary.grazing import GrazingEnvelope, GrazingSystem, grazing_value
from hypoid.analysis.exact_boundary.parameter import ParameterPath, check_interval, steps_of_settings
from hypoid.analysis.jumps import hysteresis_intervals
from hypoid.analysis.orbits import ShootingError
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.solve.settings import resolve_settings
from hypoid.solve.sweep import frequency_grid, sweep


@dataclass
class CriticalLoad:
    """Tp* (jumps end, at the cusp frequency ``w_cusp``) and the grazing load Tp_g (linear at
    every frequency above it, touching at ``w_grazing``) at one damping ratio.  For
    :func:`critical_damping` the same with zeta in place of Tp (``value_star`` / ``value_grazing``).
    """

    zeta: float
    tp: float
    parameter: str
    value_star: float
    w_cusp: float
    value_grazing: float
    w_grazing: float
    mode: str
    reason: str = ""

    @property
    def tp_star(self) -> float:
        return self.value_star if self.parameter == "tp" else math.nan

    @property
    def tp_grazing(self) -> float:
        return self.value_grazing if self.parameter == "tp" else math.nan

    def to_dict(self) -> dict:
        if self.parameter == "tp":
            return {"zeta": json_number(self.zeta), "tp_star": json_number(self.value_star), "w_cusp": json_number(self.w_cusp),
                    "tp_grazing": json_number(self.value_grazing), "w_grazing": json_number(self.w_grazing),
                    "mode": self.mode, "reason": self.reason}
        return {"tp": json_number(self.tp), "zeta_star": json_number(self.value_star), "w_cusp": json_number(self.w_cusp),
                "zeta_grazing": json_number(self.value_grazing), "w_grazing": json_number(self.w_grazing),
                "mode": self.mode, "reason": self.reason}



def _hysteresis_window(case, w_min, w_max, settings):
    """Frequency windows around the case's hysteresis loops (up and down sweeps differ)."""

    res = sweep(case, frequency_grid(w_min, w_max, 0.01), direction="both", settings=settings, parallel=False)
    return [(max(w_min, a - 0.03), min(w_max, b + 0.03)) for a, b in hysteresis_intervals(res)]


def _cusps_of(path, kind_case, w_min, w_max, settings, n_min, lam_range=None):
    """Cusps of the fold curves through the folds of ``kind_case``'s hysteresis loops, the
    curves, and those that left the parameter range before their cusp (the jumps of that loop
    end beyond the range)."""

    cusps = []
    curves = []
    escaped = []
    for a, b in _hysteresis_window(kind_case, w_min, w_max, settings):
        bs = compute_branches(kind_case, a, b, settings=settings, max_period=1)
        # both folds of a loop lie on one fold curve through its cusp: follow the upper one and
        # fall back on the next only if that curve ends without a cusp
        for bif in sorted(bs.bifurcations, key=lambda x: -x.w):
            if bif.type != "fold":
                continue
            if any(on_curve(c, bif.w, path.value0, bif.orbit.x) for c in curves):
                continue
            u0 = np.array([bif.orbit.x[0], bif.orbit.x[1], bif.w, path.value0])
            try:
                curve, cs, _ = continue_orbit_curve(path, "fold", u0, n_min=n_min, w_min=w_min, w_max=w_max,
                                                    lam_range=lam_range, max_points=150, until_cusp=True)
            except ShootingError:
                continue
            curves.append(curve)
            found = [c for c in cs if c.observable]
            cusps += found
            if found:
                break  # this window's loop is done; the next window may hold another loop
            if "left_table_range" in curve.stop_reason or "parameter_bound" in curve.stop_reason:
                # this loop's folds reach the end of the range still apart: its cusp lies beyond
                escaped.append(curve)
                break
    return cusps, curves, escaped


class _CuspTracker:
    """Continue one cusp in a second parameter mu (zeta for Tp*, Tp for zeta*).

    At the new mu the fold curve is found on the plane through the predicted cusp normal to the
    previous cusp's tangent (the fold curve crosses it transversally near its new cusp), then the
    turning point in lambda is located along the curve by a secant on the tangent's lambda part.
    """

    def __init__(self, make_path, n_min):
        self.make_path = make_path
        self.n_min = n_min
        self.history = []  # (mu, u, tau_scaled, scale)

    def start(self, mu, cusp: Cusp):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, "fold", self.n_min)
        u = np.array([cusp.p0, cusp.v0, cusp.w, cusp.value])
        scale = scale_for(u)
        r = system.evaluate(u)
        tau = tangent(r[1] * scale[None, :], None)
        self.history = [(mu, u, tau, scale)]
        return system

    def step(self, mu):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, "fold", self.n_min)
        mu0, u0, tau0, scale = self.history[-1]
        if len(self.history) >= 2:
            mu1, u1, _, _ = self.history[-2]
            pred = u0 + (u0 - u1) * (mu - mu0) / (mu0 - mu1)
        else:
            pred = u0.copy()
        cont = Arclength(system, scale)
        z_pred = pred / scale
        r = cont.correct(z_pred, tau0, (tau0, z_pred))
        if r is None:
            return None
        z, A, _, _ = r
        tau = tangent(A, tau0)
        # the cusp is the zero of the tangent's lambda part, which is linear in the arclength
        # s there (lambda ~ lambda* - c s^2): secant steps along the curve, each corrected on
        # the plane normal to the tangent at the first point
        d = tau
        s0, f0 = 0.0, d[3]
        s1 = 0.01 if f0 > 0 else -0.01
        zc, tc = z, d
        for _ in range(6):
            rr = cont.correct(z + s1 * d, d)
            if rr is None:
                return None
            t1 = tangent(rr[1], d)
            f1 = t1[3]
            zc, tc = rr[0], t1
            if abs(f1) < 1e-7 or f1 == f0:
                break
            s0, f0, s1 = s1, f1, s1 - f1 * (s1 - s0) / (f1 - f0)
        if abs(tc[3]) > 1e-4:
            return None
        if np.dot(tc, tau0) < 0:
            tc = -tc
        uc = zc * scale
        if not path.inside(uc[3]):
            return "left_range"
        self.history.append((mu, uc, tc, scale))
        obs = orbit_labels("fold", system.monodromy(uc))[0]
        return Cusp(w=float(uc[2]), value=float(uc[3]), p0=float(uc[0]), v0=float(uc[1]),
                    observable=True), obs, system.evaluations


def critical_loads(zetas, *, case: LoadCase | None = None, tp_seed: float = 2.01, fixed_mesh: bool = False,
                   table=None, extrapolate: bool = False, w_min: float = 0.1, w_max: float = 2.5,
                   settings=None, grazing: bool = True) -> list:
    """Tp*(zeta) and Tp_g(zeta) over the damping ratios ``zetas``.

    The cusp is located once (folds of the hysteresis loops at the case's load and damping --
    default Tp ``tp_seed`` at the listed zeta closest to 0.04, where Table 2's 2.01 has a single
    loop -- continued in Tp to their cusp) and then continued in zeta in steps of at most 0.004
    (:class:`_CuspTracker`), so each further zeta costs a few Newton solves, not a sweep.  With
    ``fixed_mesh`` the mesh of ``case`` (default: the table's at ``tp_seed``) stays fixed while
    Tp varies; otherwise the table's load-dependent mesh is used.
    """
    zetas = np.asarray(zetas, float).ravel()
    if zetas.size == 0 or not np.all(np.isfinite(zetas)) or np.any(zetas <= 0) or np.any(zetas > 1):
        raise ValidationError("zeta", "expected damping ratios in (0, 1]")
    w_min, w_max = check_interval(w_min, w_max)
    settings = resolve_settings(settings)
    n_min = steps_of_settings(settings)
    if case is None:
        # seed where Table 2's Tp 2.01 has a single hysteresis loop (zeta 0.04): at light damping
        # several loops coexist and the one whose cusp ends the jumps may leave the table
        case = LoadCase.from_table(tp_seed, zeta=float(zetas[np.argmin(np.abs(zetas - 0.04))]), table=table,
                                   extrapolate=extrapolate)
    elif not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")

    def make_path(z):
        return ParameterPath(case.copy(zeta=float(z)), "tp", fixed_mesh=fixed_mesh, table=table,
                             extrapolate=extrapolate)

    # seed at the case's own zeta (whether or not it is in the list), then track outwards
    z0 = float(case.zeta)
    results = {}
    # -- the cusp at z0 ---------------------------------------------------------------------
    path0 = make_path(z0)
    cusps, _, escaped = _cusps_of(path0, path0.case, w_min, w_max, settings, n_min)
    if escaped:
        for z in zetas:
            results[float(z)] = (math.nan, math.nan, f"left_table_range: at zeta = {z0:g} a hysteresis loop "
                                                     "persists beyond the table's load range (seed at a larger "
                                                     "zeta to continue the cusp)")
    elif cusps:
        top = max(cusps, key=lambda c: c.value)
        tracker = _CuspTracker(make_path, n_min)
        tracker.start(z0, top)
        if np.any(np.isclose(zetas, z0, rtol=0, atol=1e-14)):
            results[z0] = (top.value, top.w, "")
        # continue the cusp up and down in zeta from z0 through the requested values
        for side in (np.sort(zetas[zetas > z0]), np.sort(zetas[zetas < z0])[::-1]):
            tracker.history = tracker.history[:1]
            for k, z in enumerate(side):
                res = _track_to(tracker, float(z))
                if res is None or isinstance(res, str):
                    why = ("left_table_range: the cusp leaves the table's load range" if res == "left_range"
                           else "cusp continuation failed")
                    for zz in side[k:]:
                        results[float(zz)] = (math.nan, math.nan, why)
                    break
                results[float(z)] = (res.value, res.w, "")
    else:
        for z in zetas:
            results[float(z)] = (math.nan, math.nan, f"no hysteresis at Tp = {case.tp:g}, zeta = {z0:g} to start from")
    grazes = {}
    if grazing:
        # the same outward order as the cusp: each Newton solve starts from its neighbour's
        start_env = None
        for side in (np.array([z0]), np.sort(zetas[zetas > z0]), np.sort(zetas[zetas < z0])[::-1]):
            env = None
            for z in side:
                path = make_path(z)
                gs = GrazingSystem(path, n_min)
                if env is None:
                    env = GrazingEnvelope(gs, w_min, w_max)
                    if start_env is not None and start_env.candidates:
                        env.candidates = list(start_env.candidates)
                else:
                    env.gs = gs
                grazes[float(z)] = grazing_value(path, w_min, w_max, n_min=n_min, envelope=env)
                if start_env is None:
                    start_env = env
    out = []
    for z in zetas:
        star, wc, why = results.get(float(z), results.get(z0, (math.nan, math.nan, "")))
        lam_g, w_g, reason = grazes.get(float(z), (math.nan, math.nan, ""))
        msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "") if x)
        out.append(CriticalLoad(zeta=float(z), tp=math.nan, parameter="tp", value_star=star, w_cusp=wc,
                                value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table",
                                reason=msg))
    return out


def _track_to(tracker: _CuspTracker, mu: float, min_step: float = 1e-4, max_step: float = 0.004):
    """Advance the tracker to ``mu`` in steps of at most ``max_step`` (so the secant predictor
    stays on the same cusp curve), halving the step while the corrector fails."""
    mu0 = tracker.history[-1][0]
    target = mu
    step = float(np.clip(mu - mu0, -max_step, max_step))
    res = None
    while abs(tracker.history[-1][0] - target) > 1e-14:
        cur = tracker.history[-1][0]
        nxt = cur + step if abs(target - cur) > abs(step) else target
        r = tracker.step(nxt)
        if r is None:
            step *= 0.5
            if abs(step) < min_step:
                return None
            continue
        if isinstance(r, str):
            return r
        res = r[0]
    return res


def critical_load(zeta: float = 0.04, **options) -> CriticalLoad:
    """Tp* (the exact end of the jumps: the cusp of the fold curves) with its cusp frequency,
    and the grazing load Tp_g, at one damping ratio.  ``options`` as :func:`critical_loads`.

    >>> r = critical_load(zeta=0.04)      # doctest: +SKIP
    >>> r.tp_star, r.w_cusp, r.tp_grazing
    """
    return critical_loads([zeta], **options)[0]


def critical_damping(tp: float = 2.01, *, case: LoadCase | None = None, zeta_seed: float = 0.04,
                     fixed_mesh: bool = False, table=None, extrapolate: bool = False, w_min: float = 0.1,
                     w_max: float = 2.5, settings=None) -> CriticalLoad:
    """zeta* at load ``tp``: the damping above which this load stops jumping (the cusp of the
    fold curves in (w, zeta)), and zeta_g, above which its response is linear at every frequency.
    The folds are seeded at ``zeta_seed`` (or the case's zeta)."""
    settings = resolve_settings(settings)
    n_min = steps_of_settings(settings)
    w_min, w_max = check_interval(w_min, w_max)
    if case is None:
        case = LoadCase.from_table(tp, zeta=zeta_seed, table=table, extrapolate=extrapolate)
    if fixed_mesh:
        case = case.copy(tp=float(tp))
    path = ParameterPath(case, "zeta", fixed_mesh=True)
    cusps, _, escaped = _cusps_of(path, case, w_min, w_max, settings, n_min)
    if escaped:
        star, wc, why = math.nan, math.nan, "parameter_bound: a hysteresis loop persists to the largest zeta"
    elif cusps:
        top = max(cusps, key=lambda c: c.value)
        star, wc, why = top.value, top.w, ""
    else:
        star, wc, why = math.nan, math.nan, f"no hysteresis at zeta = {case.zeta:g} to start from"
    lam_g, w_g, reason = grazing_value(path, w_min, w_max, n_min=n_min)
    msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "") if x)
    return CriticalLoad(zeta=math.nan, tp=float(case.tp), parameter="zeta", value_star=star, w_cusp=wc,
                        value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table", reason=msg)
