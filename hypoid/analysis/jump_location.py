"""Locating one jump of a sweep branch precisely: at the fold where the pre-jump orbit ends, or by
bisection with continuation (the cross-check, and the answer where the branch ends in a period
doubling rather than a fold).

:func:`fold_jump` follows the sweep's orbit from the last point before the jump by Newton on the
shooting equation (:func:`hypoid.numerics.follow.follow_orbit`) to the fold; :func:`refine_jump`
re-runs the branch across the bracket with halved steps, as a finer sweep would.  Both return the
same verdict dictionary, read by :func:`hypoid.analysis.jumps.find_jumps`, which finds the
candidate brackets, classifies the jumps and assembles the analysis.
"""
from __future__ import annotations

import math

import numpy as np

from hypoid.numerics import follow
from hypoid.numerics.branch_sweep import sweep_branch
from hypoid.numerics.period_table import NO_UNIT_TABLE, steps_per_period, unit_table
from hypoid.numerics.solver_layout import METHOD_RK4, STATUS_DIVERGED, ST_FD_STD, ST_STATUS, S_LYAPUNOV, S_METHOD, S_STEPS

#: Bisection levels at least (so the step shrinks >= 8x before the persistence test).
MIN_LEVELS = 3
#: How far (in original steps) the refinement follows a jump that a finer step postpones.
MAX_EXTENSION_STEPS = 3
#: Refinement stops early (a flank) once the change falls below this fraction of the
#: persistence threshold, after two levels.
EARLY_STOP = 0.7


def _solve(prm, settings_array, freqs, x0):
    stats, ends, _ = sweep_branch(prm, np.asarray(freqs, dtype=np.float64), np.asarray(x0, np.float64),
                                  settings_array)
    return stats, ends


def refine_jump(prm: np.ndarray, settings_array: np.ndarray, w_a: float, x_a: np.ndarray, s_a: float,
                w_b: float, s_b: float, tol: float = 1e-3):
    """Bisect a candidate bracket ``w_a -> w_b`` (sweep order) by continuation.

    Each level re-runs the branch from the state ``x_a`` at ``w_a`` through the midpoint to
    ``w_b`` (two half steps) and keeps the half with the larger amplitude change.  If the finer
    steps no longer reach the post-jump state at ``w_b`` (a coarse step can push the state out of
    the old branch's shrinking basin early), the branch is followed further forward with the
    current step for up to :data:`MAX_EXTENSION_STEPS` original steps.

    Returns ``dict(w_lo, w_hi, s_lo, s_hi, d0, d_final, persistence, is_jump_shape, ok)`` where
    ``persistence = d_final / d0`` and the test ``persistence >= sqrt(width_final / width_0)``
    is in ``is_jump_shape``; ``ok`` is False if a point diverged (no verdict).  The re-runs
    compute no Lyapunov exponents (``lyapunov_periods`` 0), which they do not read.
    """
    x_a = np.asarray(x_a, dtype=float).copy()
    # The probes read Fd STD and status only: no Lyapunov exponent, so a point that does not
    # settle runs its last periods without the tangent (half the cost of such a point; measured
    # on the 30 x 20 boundary map: every cell's jumps, locations and verdicts the same)
    settings_array = np.array(settings_array, dtype=float)
    settings_array[S_LYAPUNOV] = 0.0
    h0 = abs(w_b - w_a)
    sign = 1.0 if w_b > w_a else -1.0
    d0 = abs(s_b - s_a)
    limit = w_a + sign * (1 + MAX_EXTENSION_STEPS) * h0
    d_last = d0
    levels = 0
    while abs(w_b - w_a) > 0.5 * tol or levels < MIN_LEVELS:
        if levels >= 2 and d_last < EARLY_STOP * math.sqrt(abs(w_b - w_a) / h0) * d0:
            break  # shrinking like the step: a flank; no need to locate it
        target = s_b  # the amplitude at w_b the finer steps should reproduce
        w_m = 0.5 * (w_a + w_b)
        stats, ends = _solve(prm, settings_array, [w_m, w_b], x_a)
        if np.any(stats[:, ST_STATUS] == STATUS_DIVERGED):
            return {"ok": False}
        s_m, s_b2 = stats[:, ST_FD_STD]
        if abs(s_b2 - s_a) < 0.5 * abs(target - s_a) and abs(s_m - s_a) < 0.5 * abs(target - s_a):
            # Still on the old branch at w_b with the finer step: follow it forward.
            half = 0.5 * abs(w_b - w_a)
            n_ext = int(round(abs(limit - w_b) / half))
            if n_ext < 1:
                break
            ext = w_b + sign * half * np.arange(1, n_ext + 1)
            st2, en2 = _solve(prm, settings_array, ext, ends[1])
            if np.any(st2[:, ST_STATUS] == STATUS_DIVERGED):
                return {"ok": False}
            s_all = np.concatenate([[s_b2], st2[:, ST_FD_STD]])
            x_all = np.concatenate([ends[1:2], en2])
            w_all = np.concatenate([[w_b], ext])
            k = int(np.argmax(np.abs(np.diff(s_all))))
            w_a, x_a, s_a = w_all[k], x_all[k].copy(), s_all[k]
            w_b, s_b = w_all[k + 1], s_all[k + 1]
            d_last = abs(s_b - s_a)
            levels += 1
            continue
        d1, d2 = abs(s_m - s_a), abs(s_b2 - s_m)
        if d1 >= d2:
            w_b, s_b = w_m, s_m
        else:
            w_a, x_a, s_a, s_b = w_m, ends[0].copy(), s_m, s_b2
        d_last = max(d1, d2)
        levels += 1
    width = abs(w_b - w_a)
    persistence = d_last / d0 if d0 > 0 else 0.0
    return {"ok": True, "w_lo": float(w_a), "w_hi": float(w_b), "s_lo": float(s_a), "s_hi": float(s_b),
            "d0": float(d0), "d_final": float(d_last), "persistence": float(persistence),
            "is_jump_shape": bool(persistence >= math.sqrt(width / h0)) if h0 > 0 else False}


#: Fold location: orbit-following steps per grid interval, and how close (relative, in the
#: state) the followed orbit must come to the sweep's own state at the interval's end for the
#: interval to be a flank the sweep crossed on one branch.
FOLLOW_SUBSTEPS = 2
FLANK_MATCH = 1e-4
#: ``carry`` of :func:`hypoid.numerics.follow.follow_orbit` when nothing is carried.
NO_CARRY = np.zeros(0)
def unit_table_of(prm: np.ndarray, settings_array: np.ndarray, w: float, kept: dict | None) -> np.ndarray:
    """The step grid's coefficient table at ``w`` with the frequency factored out
    (:func:`hypoid.numerics.period_table.unit_table`), kept in ``kept`` per step count (one
    branch's follows share one or two; ``prm`` is the same for all of them); None: not kept."""
    if kept is None:
        return NO_UNIT_TABLE
    n = steps_per_period(float(w), settings_array[S_STEPS])
    if n not in kept:
        kept[n] = unit_table(prm, n)
    return kept[n]


def _flank(w_a, s_a, w_b, s_b) -> dict:
    """:func:`fold_jump`'s verdict on an interval the branch crosses continuously."""
    return {"ok": True, "w_lo": float(w_a), "w_hi": float(w_b), "s_lo": float(s_a), "s_hi": float(s_b),
            "d0": abs(float(s_b - s_a)), "d_final": 0.0, "persistence": 0.0, "is_jump_shape": False}


def _followed_std(prm, settings_array, w_from, x_from, period, w_to, h0, units=None) -> float | None:
    """Fd STD of the stable period-``period`` orbit through ``x_from`` at ``w_from``, followed to
    ``w_to`` (:data:`FOLLOW_SUBSTEPS` steps per grid step ``h0``); None if it cannot be."""
    if period not in (1, 2) or w_to == w_from:
        return None
    info = np.zeros(follow.NFI)
    n_sub = max(1, int(math.ceil(abs(w_to - w_from) / h0 * FOLLOW_SUBSTEPS - 1e-9)))
    follow.follow_orbit(prm, settings_array, float(w_from), np.asarray(x_from, np.float64), int(period),
                        float(w_to), np.zeros(2), n_sub, 0, math.inf, info, NO_CARRY,
                        unit_table_of(prm, settings_array, w_from, units))
    return float(info[follow.FI_FD_STD]) if int(info[follow.FI_CODE]) == follow.FOLLOW_REACHED else None


def fold_jump(prm: np.ndarray, settings_array: np.ndarray, w_a: float, x_a: np.ndarray, s_a: float,
              period: int, w_b: float, s_b: float, x_b: np.ndarray, tol: float = 1e-3,
              period_b: int = 0, carry: np.ndarray | None = None, units: dict | None = None):
    """Locate a jump from the fold where the pre-jump branch ends (issue #15).

    The sweep's state ``x_a`` at ``w_a`` (the last point before the jump, a period-``period``
    orbit of the RK4 map) is followed towards ``w_b`` by Newton on the shooting equation
    (:func:`hypoid.numerics.follow.follow_orbit`, jitted; no transient).  If the followed orbit
    reaches ``w_b`` stable and equal to the sweep's state ``x_b`` there, the sweep never left
    the branch: a steep flank (``is_jump_shape`` False).  If the orbit ends at a fold (``det(J
    - I) -> 0``) before the search limit -- as far as the bisection looks,
    :data:`MAX_EXTENSION_STEPS` grid steps beyond ``w_b``, since a coarse step can leave a
    shrinking basin before the fold -- the jump is there.  The amplitude after the jump, at
    ``w_fold + tol / 2`` (sweep direction), is that of the orbit the sweep jumped to: the
    sweep's period-``period_b`` state ``x_b`` at ``w_b`` followed there (stable all the way);
    where it cannot be followed (``period_b`` not 1 or 2, Newton fails, it turns unstable), one
    transient from the orbit nearest the fold measures it instead.

    ``carry``: when the previous interval's call followed this orbit to ``w_a`` (a flank's dict
    carries it as ``carry``), its end there: the Newton solution at ``w_a`` is not repeated and
    the followed orbit continues from it with a secant predictor (and, should the branch end in
    the first step, an estimate of the fold at once).  ``units``: a dict in which the step grids'
    unit tables are kept across calls (None: computed per call).

    Returns the :func:`refine_jump` dict (with ``w_fold`` for a fold), or None when the orbit
    is lost otherwise (Newton fails away from a fold, a multiplier leaves the unit circle
    through -1 or as a complex pair, the search limit): the jump is then not a clean fold and
    the caller bisects.
    """
    if int(settings_array[S_METHOD]) != METHOD_RK4 or period not in (1, 2):
        return None
    info = np.zeros(follow.NFI)
    follow.follow_orbit(prm, settings_array, float(w_a), np.asarray(x_a, np.float64), int(period),
                        float(w_b), np.asarray(x_b, np.float64), FOLLOW_SUBSTEPS, MAX_EXTENSION_STEPS,
                        FLANK_MATCH, info, NO_CARRY if carry is None else carry,
                        unit_table_of(prm, settings_array, w_a, units), float(s_a), False)
    code = int(info[follow.FI_CODE])
    if code == follow.FOLLOW_REACHED:
        return {**_flank(w_a, s_a, w_b, s_b), "carry": info}
    if code != follow.FOLLOW_FOLD:
        return None
    w_fold = float(info[follow.FI_W])
    sign = 1.0 if w_b > w_a else -1.0
    h0 = abs(w_b - w_a)
    w_hi = w_fold + sign * 0.5 * tol
    s_lo = float(info[follow.FI_FD_STD])
    s_hi = _followed_std(prm, settings_array, w_b, x_b, period_b, w_hi, h0, units)
    if s_hi is None:  # the transient from the orbit at the fold, just beyond it
        stats, _ = _solve(prm, settings_array, [w_hi], info[follow.FI_P:follow.FI_V + 1])
        if stats[0, ST_STATUS] == STATUS_DIVERGED:
            return {"ok": False}
        s_hi = float(stats[0, ST_FD_STD])
    d0 = abs(s_b - s_a)
    d_final = abs(s_hi - s_lo)
    persistence = d_final / d0 if d0 > 0 else 0.0
    width = 0.5 * tol
    return {"ok": True, "w_lo": w_fold, "w_hi": float(w_hi), "s_lo": s_lo, "s_hi": s_hi,
            "d0": float(d0), "d_final": float(d_final), "persistence": float(persistence),
            "is_jump_shape": bool(persistence >= math.sqrt(width / h0)) if h0 > 0 else False,
            "w_fold": w_fold}
