"""Following a stable period-m orbit of the RK4 map in frequency, up to the fold where it ends.

:func:`follow_orbit` is the jitted core of jump location (:func:`hypoid.analysis.jump_location.fold_jump`):
natural-parameter continuation of a sweep point's orbit towards the next grid frequency, each
point solved by Newton on the shooting equation ``P^m(x) = x`` with the exact Jacobian of the
period map (:func:`hypoid.numerics.newton_shooting.newton_orbit`, the sweeps' own Newton on the sweeps'
own map), each checked stable (spectral radius of the monodromy below 1).  No transient is
integrated, so the cost is a few Newton periods per point instead of the tens to hundreds of
transient periods a finer-stepped re-run of the sweep spends near a jump.

Two outcomes say something:

* ``FOLLOW_REACHED``: the orbit is followed, stable all the way, to ``w_b`` and it *is* the
  sweep's state there: the sweep never left this branch across the interval (a steep flank);
* ``FOLLOW_FOLD``: the orbit ends at a fold (saddle-node: ``det(J - I) -> 0``) before the search
  limit.  Near a fold ``det(J - I)`` vanishes like ``sqrt(w_fold - w)``, so ``det^2`` is linear
  in ``w`` to leading order: the fold is extrapolated from the last two stable points and
  approached (to :data:`FOLD_APPROACH` of the remaining distance each time, with the predictor
  ``x = x_f + a sqrt(w_fold - w)``) until the last stable point is within :data:`FOLD_W_TOL` of
  the estimate; towards a failed point, with no estimate short of it, by bisection.

Everything else (Newton fails away from a fold, a multiplier leaves the unit circle through -1
or as a complex pair, the search limit) is ``FOLLOW_NONE``: the caller bisects.  (Flips are
left to the bisection: at the Tp 0.99 sweep's two the pre-jump point has not converged -- its
period-1 orbit is already unstable there -- so there is no stable orbit to follow.)
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import ETA, TP
from hypoid.numerics.newton_shooting import newton_orbit
from hypoid.numerics.period_stats import NPS, window_statistics
from hypoid.numerics.period_table import frequency_table, steps_per_period, unit_table
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.solver_layout import S_SS_TOL, S_STEPS
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.numerics.tangent import spectral_radius

FOLLOW_NONE, FOLLOW_REACHED, FOLLOW_FOLD = 0, 1, 2
#: ``info`` array of :func:`follow_orbit`.
(FI_CODE, FI_W, FI_P, FI_V, FI_FD_STD, FI_PERIODS, FI_DET, FI_POINTS,
 FI_W_PREV, FI_P_PREV, FI_V_PREV, FI_DET_PREV) = range(12)
NFI = 12
#: Approach of a fold from the last stable point: this fraction of the way to the estimated
#: fold; towards the nearest failed point when there is no estimate short of it, bisection (an
#: estimate far from the fold says little, and 0.8 of the way to a failed point can take
#: many failed Newton solves to come back to the fold).
FOLD_APPROACH = 0.8
FAIL_APPROACH = 0.5
#: The fold is located when successive estimates (and the last stable point) agree to this [-].
FOLD_W_TOL = 1e-7
#: A located fold must have brought det(J - I)^2 down to this fraction of its value at the start
#: (it vanishes at the fold; a Newton failure elsewhere leaves it large).
FOLD_DET_DROP = 1e-2
#: Approach steps of the fold location at most.
FOLD_MAX_STEPS = 40


@njit(cache=True, nogil=True)
def _period_grid(prm, w, settings, unit):
    """The sweeps' RK4 grid at ``w``: ``(period, h, shift, coefficient table)``; ``unit`` as in
    :func:`orbit_at`."""
    n_steps = steps_per_period(w, settings[S_STEPS])
    period = 2.0 * np.pi / w
    if unit.shape[0] != 2 * n_steps + 1:
        unit = unit_table(prm, n_steps)
    table = frequency_table(w, unit)
    return period, period / n_steps, (1.0 + prm[ETA]) * prm[TP], table


@njit(cache=True, nogil=True)
def orbit_at(prm, w, x, m, settings, unit, J, pts, stats=True):
    """Newton on ``P^m(x) = x`` at ``w`` from ``x`` (updated in place to the orbit).

    Returns ``(ok, rho, det, fd_std, periods)``: ``ok`` when Newton converged to a finite orbit;
    ``rho`` the spectral radius of its monodromy ``J``, ``det = det(J - I)``, ``fd_std`` the
    orbit's Fd STD (its ``m`` periods' statistics, as a sweep's steady window; NaN with
    ``stats`` False: then no Newton period gathers statistics, which only observe the
    trajectory, and :func:`orbit_std` gives the same number when it is wanted), ``periods`` the
    periods integrated; ``pts[j]`` = ``P^j(x)``, ``j < m``.  ``unit``: the
    :func:`~hypoid.numerics.period_table.unit_table` of ``w``'s step count if the caller has it
    (any other length: computed here).
    """
    period, h, shift, table = _period_grid(prm, w, settings, unit)
    n_steps = table.shape[0] // 2
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    ps_win = np.empty((m, NPS if stats else 0))
    x_end = np.empty(2)
    x_first = np.empty(2)
    ok, res, used = newton_orbit(x, prm, w, h, table, maps, built, shift, m, settings[S_SS_TOL],
                                 ps_win, pts, x_end, J, x_first)
    if not ok:
        return False, np.inf, np.nan, np.nan, used
    det = (J[0, 0] - 1.0) * (J[1, 1] - 1.0) - J[0, 1] * J[1, 0]
    fd_std = window_statistics(ps_win, 0, m, period, shift)[0] if stats else np.nan
    return True, spectral_radius(J), det, fd_std, used


@njit(cache=True, nogil=True)
def orbit_std(prm, w, x, m, settings, unit):
    """Fd STD of the period-``m`` orbit through ``x`` at ``w``: its ``m`` periods' statistics,
    bit for bit what :func:`orbit_at` with ``stats`` reports for the orbit it converged to (the
    same periods from the same state; the Jacobian option does not change the trajectory)."""
    period, h, shift, table = _period_grid(prm, w, settings, unit)
    n_steps = table.shape[0] // 2
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    ps_win = np.empty((m, NPS))
    y = x.copy()
    for j in range(m):
        rk4_period(y, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps_win[j],
                   np.zeros((0, 3)), 0, np.zeros((0, 2)))
    return window_statistics(ps_win, 0, m, period, shift)[0]


@njit(cache=True, nogil=True)
def _distance(pts, m, x_b):
    """Relative distance of the nearest of the orbit's ``m`` stroboscopic points to ``x_b``."""
    scale = 1.0 + max(abs(x_b[0]), abs(x_b[1]))
    best = np.inf
    for j in range(m):
        best = min(best, max(abs(pts[j, 0] - x_b[0]), abs(pts[j, 1] - x_b[1])) / scale)
    return best


@njit(cache=True, nogil=True)
def _predict(x, xq0, xq1, xp0, xp1, t):
    """``x = x_q + t (x_q - x_p)``: the predictor from the last two stable points."""
    x[0] = xq0 + t * (xq0 - xp0)
    x[1] = xq1 + t * (xq1 - xp1)


@njit(cache=True, nogil=True)
def _point(prm, w, x, m, settings, unit, J, pts, info):
    """:func:`orbit_at` without statistics (only the point the caller reports needs its Fd STD:
    :func:`_report`), counted in ``info``; returns ``(ok, rho, det)``."""
    ok, rho, det, _, used = orbit_at(prm, w, x, m, settings, unit, J, pts, False)
    info[FI_PERIODS] += used
    info[FI_POINTS] += 1
    return ok, rho, det


@njit(cache=True, nogil=True)
def _report(prm, settings, unit, m, info, code, w, x0, x1, s, det, measure, wp, xp0, xp1, dp):
    """Fill ``info`` with an outcome: the orbit ``(x0, x1)`` at ``w``, its ``det(J - I)`` and Fd
    STD ``s`` (NaN: not known yet; then, with ``measure``, measured by :func:`orbit_std`, one
    pass over the orbit's ``m`` periods), and the stable point before it (``wp`` NaN: none)."""
    if measure and not np.isfinite(s):
        s = orbit_std(prm, w, np.array([x0, x1]), m, settings, unit)
        info[FI_PERIODS] += m
    info[FI_CODE] = code
    info[FI_W], info[FI_P], info[FI_V], info[FI_FD_STD], info[FI_DET] = w, x0, x1, s, det
    info[FI_W_PREV], info[FI_P_PREV], info[FI_V_PREV], info[FI_DET_PREV] = wp, xp0, xp1, dp


@njit(cache=True, nogil=True)
def follow_orbit(prm, settings, w_a, x_a, m, w_b, x_b, n_sub, n_ext, match_tol, info, carry, unit,
                 s_a=np.nan, reached_std=True):
    """Follow the stable period-``m`` orbit through ``x_a`` at ``w_a`` towards ``w_b``.

    ``carry``: the ``info`` of a previous call that followed this orbit to ``w_a`` already
    (``FOLLOW_REACHED`` there; anything else, e.g. ``np.zeros(0)``: none).  Its Newton solution
    at ``w_a`` is then not repeated, the orbit continues from that solution rather than from
    ``x_a``, and the stable point before it gives the first step a secant predictor and a fold
    in the first step an estimate at once; ``s_a`` is then the Fd STD to report for the orbit at
    ``w_a`` if it is the one reported (a fold before the first stable step).  Without a carry
    the orbit at ``w_a`` is solved here and its Fd STD measured if reported.
    ``unit``: :func:`~hypoid.numerics.period_table.unit_table` of ``w_a``'s step count if the
    caller keeps it (one table per step count serves every call; any other length: computed
    here).  ``reached_std`` False: a ``FOLLOW_REACHED`` outcome's Fd STD is not wanted (NaN; the
    flank test needs only the state), which saves a pass over the orbit.

    Steps of ``(w_b - w_a) / n_sub`` run to ``w_b`` and on for ``n_ext`` more grid intervals
    (a coarse sweep step can leave a shrinking basin before its fold).  At ``w_b`` the orbit is
    compared with the sweep's state ``x_b`` there: within ``match_tol`` (relative, nearest
    stroboscopic point) it is ``FOLLOW_REACHED``.  ``info`` (:data:`NFI`) receives the code,
    the frequency (``w_b`` or the fold), the last stable orbit's state and Fd STD (at ``w_b``,
    or nearest the fold), the periods integrated, ``det(J - I)`` there and the points solved,
    and the stable point before it (``FI_*_PREV``: what a next call's ``carry`` reads).
    """
    info[FI_CODE] = FOLLOW_NONE
    info[FI_PERIODS] = 0.0
    info[FI_POINTS] = 0.0
    J = np.empty((2, 2))
    pts = np.empty((m, 2))
    x = x_a.copy()
    n_a = steps_per_period(w_a, settings[S_STEPS])
    if unit.shape[0] != 2 * n_a + 1:
        unit = unit_table(prm, n_a)  # shared by the points while N holds
    # the last two stable points (w, x, det): p = older, q = newer
    wp, xp0, xp1, dp = np.nan, 0.0, 0.0, np.nan
    s0 = np.nan  # the Fd STD of the orbit at w_a: measured only if it is the one reported
    if carry.shape[0] == NFI and carry[FI_CODE] == FOLLOW_REACHED:
        det0, s0 = carry[FI_DET], s_a
        x[0], x[1] = carry[FI_P], carry[FI_V]
        if np.isfinite(carry[FI_W_PREV]):
            wp, xp0, xp1, dp = carry[FI_W_PREV], carry[FI_P_PREV], carry[FI_V_PREV], carry[FI_DET_PREV]
    else:
        ok, rho, det0 = _point(prm, w_a, x, m, settings, unit, J, pts, info)
        if not ok or not rho < 1.0:
            return
    if det0 == 0.0:
        return
    step = (w_b - w_a) / n_sub
    n_total = n_sub * (1 + n_ext)
    wq, xq0, xq1, dq, sq = w_a, x[0], x[1], det0, s0
    w_fail = np.nan
    for k in range(1, n_total + 1):
        w = w_a + k * step
        # secant predictor (none from the first point)
        _predict(x, xq0, xq1, xp0, xp1, (w - wq) / (wq - wp) if np.isfinite(wp) else 0.0)
        ok, rho, det = _point(prm, w, x, m, settings, unit, J, pts, info)
        if not ok or not rho < 1.0 or det * dq <= 0.0:
            w_fail = w
            break
        wp, xp0, xp1, dp = wq, xq0, xq1, dq
        wq, xq0, xq1, dq, sq = w, x[0], x[1], det, np.nan
        if k == n_sub and _distance(pts, m, x_b) <= match_tol:
            _report(prm, settings, unit, m, info, FOLLOW_REACHED, w, xq0, xq1, sq, dq, reached_std,
                    wp, xp0, xp1, dp)
            return
    if not np.isfinite(w_fail):
        return  # stable up to the search limit: no fold here
    # Locate the fold between wq (stable) and w_fail.
    w_hi = w_fail
    for _ in range(FOLD_MAX_STEPS):
        wf = np.nan
        if np.isfinite(wp) and dq * dq < dp * dp:
            wf = wq + (wq - wp) * dq * dq / (dp * dp - dq * dq)
        if np.isfinite(wf) and abs(wf - wq) <= FOLD_W_TOL and dq * dq <= FOLD_DET_DROP * det0 * det0:
            if (wf - wq) * (w_hi - wq) >= 0.0 and abs(wf - wq) <= abs(w_hi - wq) + FOLD_W_TOL:
                _report(prm, settings, unit, m, info, FOLLOW_FOLD, wq, xq0, xq1, sq, dq, True,
                        wp, xp0, xp1, dp)
                info[FI_W] = wf  # the fold itself; the orbit reported is the last stable one
            return
        if abs(w_hi - wq) <= FOLD_W_TOL:
            return  # the branch is lost here without det(J - I) vanishing: not a fold
        target, approach = w_hi, FAIL_APPROACH
        if np.isfinite(wf) and (wf - wq) * (w_hi - wq) > 0.0 and abs(wf - wq) < abs(w_hi - wq):
            target, approach = wf, FOLD_APPROACH
        w = wq + approach * (target - wq)
        # predictor x = x_f + a sqrt(wf - w), fitted to the last two points (none without them)
        t = 0.0
        if np.isfinite(wf) and target == wf and np.isfinite(wp):
            r_q = np.sqrt(abs(wf - wq))
            t = (np.sqrt(abs(wf - w)) - r_q) / (r_q - np.sqrt(abs(wf - wp)))
        _predict(x, xq0, xq1, xp0, xp1, t)
        ok, rho, det = _point(prm, w, x, m, settings, unit, J, pts, info)
        if ok and rho < 1.0 and det * dq > 0.0:
            wp, xp0, xp1, dp = wq, xq0, xq1, dq
            wq, xq0, xq1, dq, sq = w, x[0], x[1], det, np.nan
        else:
            w_hi = w
