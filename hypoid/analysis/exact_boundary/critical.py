"""Critical values: Tp*(zeta) by continuing the cusp in zeta, zeta* at a fixed load, with the grazing values."""
from __future__ import annotations

import math
import os
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from hypoid.analysis.continuation import compute_branches
from hypoid.analysis.exact_boundary.curves import json_number
from hypoid.analysis.exact_boundary.folds import continue_orbit_curve, on_curve, seed_back_grazing_from_sweep
from hypoid.analysis.exact_boundary.grazing import GrazingEnvelope, GrazingSystem, grazing_value
from hypoid.analysis.exact_boundary.parameter import ParameterPath, check_interval, steps_of_settings
from hypoid.analysis.exact_boundary.tracker import TurnTracker, track_to
from hypoid.analysis.jumps import hysteresis_intervals
from hypoid.analysis.orbits import ShootingError
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.solve.settings import resolve_settings
from hypoid.solve.sweep import frequency_grid, sweep


@dataclass
class CriticalLoad:
    """Tp* (jumps end, at the cusp frequency ``w_cusp``) and the grazing load Tp_g (linear at
    every frequency above it, touching at ``w_grazing``) at one damping ratio, and the back-side
    grazing load Tp_b (``value_back_grazing``: the top of the back-grazing curve, above which the
    stable orbits it passes through no longer reach the back flank: no double-sided impacts;
    touching at ``w_back_grazing``).  For :func:`critical_damping` the same with zeta in place
    of Tp (``value_star`` / ``value_grazing`` / ``value_back_grazing``).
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
    value_back_grazing: float = math.nan
    w_back_grazing: float = math.nan

    @property
    def tp_star(self) -> float:
        return self.value_star if self.parameter == "tp" else math.nan

    @property
    def tp_grazing(self) -> float:
        return self.value_grazing if self.parameter == "tp" else math.nan

    @property
    def tp_back_grazing(self) -> float:
        return self.value_back_grazing if self.parameter == "tp" else math.nan

    def to_dict(self) -> dict:
        if self.parameter == "tp":
            return {"zeta": json_number(self.zeta), "tp_star": json_number(self.value_star), "w_cusp": json_number(self.w_cusp),
                    "tp_grazing": json_number(self.value_grazing), "w_grazing": json_number(self.w_grazing),
                    "tp_back_grazing": json_number(self.value_back_grazing),
                    "w_back_grazing": json_number(self.w_back_grazing), "mode": self.mode, "reason": self.reason}
        return {"tp": json_number(self.tp), "zeta_star": json_number(self.value_star), "w_cusp": json_number(self.w_cusp),
                "zeta_grazing": json_number(self.value_grazing), "w_grazing": json_number(self.w_grazing),
                "zeta_back_grazing": json_number(self.value_back_grazing),
                "w_back_grazing": json_number(self.w_back_grazing), "mode": self.mode, "reason": self.reason}



def _seed_sweep(case, w_min, w_max, settings):
    """The seed case's up/down sweep on a 0.01 grid, and the frequency windows around its
    hysteresis loops (up and down sweeps differ)."""

    res = sweep(case, frequency_grid(w_min, w_max, 0.01), direction="both", settings=settings, parallel=False)
    return res, [(max(w_min, a - 0.03), min(w_max, b + 0.03)) for a, b in hysteresis_intervals(res)]


def _back_top_of(path, res, w_min, w_max, n_min, lam_range=None):
    """``(top, reason)``: the largest-lambda turning point, on a stable orbit, of the back-side
    grazing curves through the back-side touches of the seed sweep ``res``; None with a reason
    when there is none (no touch to start from, or every curve leaves the range first)."""

    seeds = seed_back_grazing_from_sweep(res)
    if not seeds:
        return None, f"no back-side contact at {path.parameter} = {path.value0:g} to start from"
    tops, curves = [], []
    for w, x in seeds:
        if any(on_curve(c, w, path.value0, x) for c in curves):
            continue
        try:
            curve, turns, _ = continue_orbit_curve(path, "back_grazing", np.array([x[0], x[1], w, path.value0]),
                                                   n_min=n_min, w_min=w_min, w_max=w_max, lam_range=lam_range,
                                                   max_points=150, until_cusp=True)
        except ShootingError:
            continue
        curves.append(curve)
        tops += [t for t in turns if t.observable]
    if tops:
        return max(tops, key=lambda t: t.value), ""
    if any("left_table_range" in c.stop_reason or "parameter_bound" in c.stop_reason for c in curves):
        return None, "left_table_range: back-side contact persists beyond the range"
    return None, "back-side grazing curve not continued to its top"


def _cusps_of(path, kind_case, windows, w_min, w_max, settings, n_min, lam_range=None):
    """Cusps of the fold curves through the folds of ``kind_case``'s hysteresis loops (in the
    frequency ``windows``), the curves, and those that left the parameter range before their
    cusp (the jumps of that loop end beyond the range)."""

    cusps = []
    curves = []
    escaped = []
    for a, b in windows:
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


def critical_loads(zetas, *, case: LoadCase | None = None, tp_seed: float = 2.01, fixed_mesh: bool = False,
                   table=None, extrapolate: bool = False, w_min: float = 0.1, w_max: float = 2.5,
                   settings=None, grazing: bool = True, back_grazing: bool = False,
                   workers: int | None = None) -> list:
    """Tp*(zeta), Tp_g(zeta) and the back-side grazing load Tp_b(zeta) over the damping ratios ``zetas``.

    The cusp is located once (folds of the hysteresis loops at the case's load and damping --
    default Tp ``tp_seed`` at the listed zeta closest to 0.04, where Table 2's 2.01 has a single
    loop -- continued in Tp to their cusp) and then continued in zeta in steps of at most 0.004
    (:class:`~hypoid.analysis.exact_boundary.tracker.TurnTracker`), so each further zeta costs a few Newton solves, not a sweep.  With
    ``fixed_mesh`` the mesh of ``case`` (default: the table's at ``tp_seed``) stays fixed while
    Tp varies; otherwise the table's load-dependent mesh is used.  With ``back_grazing`` the
    top of the back-side grazing curve (seeded where the seed case's sweep first reaches p = -1)
    is continued in zeta the same way (off by default: where that continuation fails the top
    is found afresh from a sweep, which can make a long series several times slower).

    ``workers``: threads (default: this machine's cores; 1 runs everything in this thread).  The
    continuations are chains in zeta -- each solve starts from its neighbour's -- so what runs
    side by side are the independent chains: the cusp above and below the seed zeta, the grazing
    envelope above and below it, the back-side top likewise, and the seed sweep beside the
    grazing scan.  Each chain is the same computation whichever thread runs it, so the results
    are the same, bit for bit, for any ``workers``.
    """
    zetas = np.asarray(zetas, float).ravel()
    if zetas.size == 0 or not np.all(np.isfinite(zetas)) or np.any(zetas <= 0) or np.any(zetas > 1):
        raise ValidationError("zeta", "expected damping ratios in (0, 1]")
    if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ValidationError("workers", f"expected a whole number >= 1, got {workers!r}")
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

    # seed at the case's own zeta (whether or not it is in the list), then track outwards
    z0 = float(case.zeta)
    path0 = ParameterPath(case, "tp", fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
    make_path = path0.at_zeta
    sides = (np.sort(zetas[zetas > z0]), np.sort(zetas[zetas < z0])[::-1])
    n_workers = int(workers) if workers is not None else (os.cpu_count() or 1)
    with (ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="hypoid-boundary") if n_workers > 1
          else _InlineExecutor()) as pool:
        # the seed sweep and the grazing scan at z0 side by side, then each chain on its own
        seed = pool.submit(_seed_cusps, path0, w_min, w_max, settings, n_min)
        grazes = {}
        if grazing:
            env0 = GrazingEnvelope(GrazingSystem(path0, n_min), w_min, w_max)
            g0 = pool.submit(grazing_value, path0, w_min, w_max, n_min=n_min, envelope=env0)
            grazes[z0] = g0.result()
            g_sides = [pool.submit(_grazing_side, make_path, side, env0.candidates, w_min, w_max, n_min)
                       for side in sides]
        res0, cusps, escaped = seed.result()
        # -- the cusp at z0, continued in zeta ----------------------------------------------
        if escaped:
            results = dict.fromkeys(map(float, zetas), (
                math.nan, math.nan, f"left_table_range: at zeta = {z0:g} a hysteresis loop persists beyond the "
                                    "table's load range (seed at a larger zeta to continue the cusp)"))
        elif cusps:
            results = _track_series(pool, lambda: TurnTracker(make_path, n_min), z0,
                                    max(cusps, key=lambda c: c.value), zetas, sides, "the cusp")
        else:
            results = dict.fromkeys(map(float, zetas), (
                math.nan, math.nan, f"no hysteresis at Tp = {case.tp:g}, zeta = {z0:g} to start from"))
        # -- the top of the back-side grazing curve, continued in zeta the same way ---------
        backs = {}
        if back_grazing:
            top, why = _back_top_of(path0, res0, w_min, w_max, n_min)
            if top is None:
                backs = dict.fromkeys(map(float, zetas), (math.nan, math.nan, why))
            else:
                def reseed(z, last):
                    # the top found afresh: a sweep below the last top's load, where the back-side
                    # contact is present (Tp_b falls by ~25 per unit of zeta here), and its
                    # back-grazing curve up to the top
                    path = make_path(z)
                    for drop in (0.1, 0.3, 0.6):
                        seed_case = path.case_at(max(path.bounds[0], last.value - drop))
                        seed_path = ParameterPath(seed_case, "tp", fixed_mesh=not path.table_mesh, table=table,
                                                  extrapolate=extrapolate)
                        res = sweep(seed_case, frequency_grid(max(w_min, last.w - 0.1), min(w_max, last.w + 0.1),
                                                              0.005),
                                    direction="both", settings=settings, parallel=False)
                        found = _back_top_of(seed_path, res, w_min, w_max, n_min)[0]
                        if found is not None:
                            return found
                    return None

                backs = _track_series(pool, lambda: TurnTracker(make_path, n_min, kind="back_grazing"), z0, top,
                                      zetas, sides, "the back-side grazing top", reseed=reseed)
        if grazing:
            for f in g_sides:
                grazes.update(f.result())
    out = []
    for z in zetas:
        star, wc, why = results.get(float(z), (math.nan, math.nan, ""))
        lam_g, w_g, reason = grazes.get(float(z), (math.nan, math.nan, ""))
        lam_b, w_b, why_b = backs.get(float(z), (math.nan, math.nan, ""))
        msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "",
                                    f"back-side grazing: {why_b}" if why_b else "") if x)
        out.append(CriticalLoad(zeta=float(z), tp=math.nan, parameter="tp", value_star=star, w_cusp=wc,
                                value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table",
                                reason=msg, value_back_grazing=lam_b, w_back_grazing=w_b))
    return out


class _InlineExecutor:
    """``submit`` runs the call at once in this thread (``workers=1``): the same chains, in order."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def submit(self, fn, *args, **kwargs):
        fut = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as err:  # noqa: BLE001  (re-raised by .result(), as a pool would)
            fut.set_exception(err)
        return fut


def _seed_cusps(path0, w_min, w_max, settings, n_min):
    """The seed case's sweep and the cusps of the fold curves through its hysteresis loops."""
    res0, windows = _seed_sweep(path0.case, w_min, w_max, settings)
    cusps, _, escaped = _cusps_of(path0, path0.case, windows, w_min, w_max, settings, n_min)
    return res0, cusps, escaped


def _grazing_side(make_path, side, candidates, w_min, w_max, n_min) -> dict:
    """``{zeta: (lambda_g, w_g, reason)}`` along ``side`` (zetas moving away from the seed), each
    envelope's Newton solves starting from the previous zeta's (the seed's ``candidates`` first)."""
    out = {}
    env = None
    for z in side:
        path = make_path(z)
        gs = GrazingSystem(path, n_min)
        if env is None:
            env = GrazingEnvelope(gs, w_min, w_max)
            if candidates:
                env.candidates = list(candidates)
        else:
            env.gs = gs
        out[float(z)] = grazing_value(path, w_min, w_max, n_min=n_min, envelope=env)
    return out


def _track_series(pool, new_tracker, z0: float, top, zetas, sides, what: str, reseed=None) -> dict:
    """``{zeta: (value, w, reason)}``: the turning point ``top`` found at ``z0`` continued up and
    down in zeta through the requested values (NaN with a reason past where it fails or leaves
    the range), the two ``sides`` as two tasks of ``pool``.  A turning point reached on an
    unstable orbit says so in the reason.  ``reseed(zeta, last)``: where the continuation fails,
    a turning point found afresh at that zeta (``last``: the previous one), from which the
    tracking goes on; None if there is none."""
    out = {}
    if np.any(np.isclose(zetas, z0, rtol=0, atol=1e-14)):
        out[z0] = (top.value, top.w, "")
    futures = [pool.submit(_track_side, new_tracker(), z0, top, side, what, reseed) for side in sides]
    for f in futures:
        out.update(f.result())
    return out


def _track_side(tracker: TurnTracker, z0: float, top, side, what: str, reseed=None) -> dict:
    """One side of :func:`_track_series`: ``top`` at ``z0`` tracked through ``side`` in order."""
    tracker.start(z0, top)
    out = {}
    last = top
    for k, z in enumerate(side):
        res = track_to(tracker, float(z))
        if res is None and reseed is not None:
            fresh = reseed(float(z), last)
            if fresh is not None:
                tracker.start(float(z), fresh)
                res = fresh, "stable"
        if res is None or isinstance(res, str):
            why = (f"left_table_range: {what} leaves the table's load range" if res == "left_range"
                   else f"{what}: continuation failed")
            out.update(dict.fromkeys(map(float, side[k:]), (math.nan, math.nan, why)))
            break
        cusp, label = res
        last = cusp
        note = "" if label in ("jump", "stable") else f"{what} is on an unstable orbit"
        out[float(z)] = (cusp.value, cusp.w, note)
    return out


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
    res0, windows = _seed_sweep(case, w_min, w_max, settings)
    cusps, _, escaped = _cusps_of(path, case, windows, w_min, w_max, settings, n_min)
    if escaped:
        star, wc, why = math.nan, math.nan, "parameter_bound: a hysteresis loop persists to the largest zeta"
    elif cusps:
        top = max(cusps, key=lambda c: c.value)
        star, wc, why = top.value, top.w, ""
    else:
        star, wc, why = math.nan, math.nan, f"no hysteresis at zeta = {case.zeta:g} to start from"
    lam_g, w_g, reason = grazing_value(path, w_min, w_max, n_min=n_min)
    top, why_b = _back_top_of(path, res0, w_min, w_max, n_min)
    lam_b, w_b = (top.value, top.w) if top is not None else (math.nan, math.nan)
    msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "",
                                f"back-side grazing: {why_b}" if why_b else "") if x)
    return CriticalLoad(zeta=math.nan, tp=float(case.tp), parameter="zeta", value_star=star, w_cusp=wc,
                        value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table", reason=msg,
                        value_back_grazing=lam_b, w_back_grazing=w_b)
