"""Newton acceleration of the steady state (``S_ACCELERATE``, RK4 only): Newton on the shooting
equation and the tests that decide whether its orbit may replace iterating.

The shooting equation ``P^m(x) = x`` (m = 1, 2) is solved by Newton with the exact Jacobian of
the period map (:func:`~hypoid.numerics.rk4.rk4_period`'s Jacobian option) from the start state
(in a sweep, the previous frequency's orbit; told its period and, on a period-1 branch, started
from the orbit extrapolated from the two points before) and again after ``NEWTON_TRIES``
transient periods.  A stable orbit found is kept and every further period of the transient is
checked against it.
The orbit replaces iterating only when it is stable, the current state lies where the map is
linear about it to within the contraction margin, the transient is approaching it, the
linearized transient would pass the stroboscopic test well within ``max_periods``, and the real
transient, shadowed through its widest predicted swing, keeps the orbit's contact structure.
Otherwise the stroboscopic loop (:func:`hypoid.numerics.steady.solve_frequency_sampled`) simply
carries on; with ``S_ACCELERATE`` off it is the only path.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.period_stats import NPS, PS_EVENTS, PS_MASK
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.solver_layout import DISTINCT_POINTS, DIVERGENCE_BOUND
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.numerics.tangent import spectral_radius


# Newton-accelerated steady state (``S_ACCELERATE``): the transient periods after which the
# shooting equation P^m(x) = x is tried from the current state (geometric, so a point whose
# transient first has to leave a vanished branch gets a second chance near its new attractor
# at a bounded extra cost), the orders m tried, and the Newton budget per try.
NEWTON_TRIES = (2, 12, 32, 64, 128, 256)
NEWTON_MAX_ORDER = 2
NEWTON_MAX_ITER = 8
#: Newton stops once the residual is below this fraction of the steady-state tolerance (one
#: more quadratic step costs one evaluation and makes the orbit independent of the start).
NEWTON_TOL_FRACTION = 1e-3
#: Newton's answer replaces iterating only if iterating would have converged (predicted from
#: the linearized transient) within this fraction of ``max_periods``: the stroboscopic verdict
#: on slow points (multipliers near the unit circle) is left to the stroboscopic detector.
NEWTON_HORIZON = 0.8
#: The shadowing (:func:`shadow_transient`) ends past the widest predicted swing once the real
#: deviation has shrunk below this fraction of it (0.25 before: ~4 periods more per impacting
#: point at a multiplier ~0.83, with the same verdicts on all five loads and the damping study).
SHADOW_FRACTION = 0.5


@njit(cache=True, nogil=True)
def newton_orbit(xs, prm, w, h, table, maps, built, shift, m, tol, ps_win, pts, x_end, J, x_first):
    """Newton on the shooting equation ``P^m(x) = x`` of the RK4 period map from ``xs``.

    Each evaluation is ``m`` periods of :func:`~hypoid.numerics.rk4.rk4_period` with its Jacobian
    option, so the statistics of the last evaluation (``ps_win``, ``m`` rows) are those of the
    orbit through the returned state, exactly what the stroboscopic window would average.
    Gives up (returns ``ok = False``) at a non-finite value, a residual that grows (the start
    is outside Newton's region: a jump is under way) or after ``NEWTON_MAX_ITER`` steps.

    Returns ``(ok, residual, periods)``: ``xs`` holds the solution, ``x_end = P^m(xs)``, ``J``
    the monodromy of ``P^m`` at ``xs``; ``residual = max|P^m(xs) - xs| / (1 + max|xs|)``;
    ``pts[j] = P^j(xs)`` for ``j < m`` (the orbit's stroboscopic points); ``x_first`` is
    ``P^m`` of the start state (the first evaluation), for :func:`accept_newton`.
    """
    periods = 0
    prev = np.inf
    for it in range(NEWTON_MAX_ITER + 1):
        x_end[0] = xs[0]
        x_end[1] = xs[1]
        J[0, 0] = 1.0
        J[0, 1] = 0.0
        J[1, 0] = 0.0
        J[1, 1] = 1.0
        for j in range(m):
            pts[j, 0] = x_end[0]
            pts[j, 1] = x_end[1]
            rk4_period(x_end, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps_win[j],
                       np.zeros((0, 3)), 0, J)
        periods += m
        if it == 0:
            x_first[0] = x_end[0]
            x_first[1] = x_end[1]
        g0 = x_end[0] - xs[0]
        g1 = x_end[1] - xs[1]
        res = max(abs(g0), abs(g1)) / (1.0 + max(abs(xs[0]), abs(xs[1])))
        if not np.isfinite(res) or abs(x_end[0]) > DIVERGENCE_BOUND:
            return False, res, periods
        if res <= NEWTON_TOL_FRACTION * tol or (res <= tol and res >= 0.5 * prev):
            # converged (or stagnating at rounding level, below the tolerance)
            return True, res, periods
        if res >= prev or it == NEWTON_MAX_ITER:
            return False, res, periods
        prev = res
        a00 = J[0, 0] - 1.0
        a01 = J[0, 1]
        a10 = J[1, 0]
        a11 = J[1, 1] - 1.0
        det = a00 * a11 - a01 * a10
        if det == 0.0 or not np.isfinite(det):
            return False, res, periods
        xs[0] -= (a11 * g0 - a01 * g1) / det
        xs[1] -= (-a10 * g0 + a00 * g1) / det
    return False, np.inf, periods


@njit(cache=True, nogil=True)
def accept_newton(x, x_prev, x_next, xs, J, rho, m, k, tol_abs, max_periods):
    """Whether a stable Newton orbit ``xs`` of ``P^m`` is what iterating from ``x`` would reach.

    ``x_prev`` is the state ``m`` periods before ``x``, ``x_next = P^m(x)``, ``J`` the
    monodromy at ``xs`` and ``rho`` its spectral radius (< 1).  Three conditions on the
    transient that Newton replaces, all of which must hold:

    * it lies where the map is linear about the orbit to well within the contraction margin:
      ``|P^m(x) - xs - J (x - xs)| <= (1 - rho) |x - xs| / 2``.  Then the next iterate is
      closer than ``(1 + rho) / 2`` of the distance (for the spectral norm of J, approximately),
      so iterating converges to ``xs`` rather than to a coexisting attractor: a start beyond the
      saddle of a nearby fold, or on another orbit, is far outside this region;
    * it is approaching ``xs``: the distance from ``x_prev`` has shrunk (Euclidean, which the
      lightly damped rotation of the stroboscopic map roughly preserves where the max norm
      would not);
    * the linearized transient ``e_(i+1) = J e_i`` (accurate here, by the first condition)
      passes the stroboscopic test (two consecutive changes ``|(J - I) e_i|`` below the
      tolerance) within ``NEWTON_HORIZON * max_periods``, so points whose transient the detector
      would give up on, or only just accept, stay with the detector and keep its verdict.
    """
    e0 = x[0] - xs[0]
    e1 = x[1] - xs[1]
    e_k = np.sqrt(e0 * e0 + e1 * e1)
    if e_k <= tol_abs:
        return True
    if not in_linear_region(x, x_next, xs, J, rho):
        return False
    e_prev = np.sqrt((x_prev[0] - xs[0]) ** 2 + (x_prev[1] - xs[1]) ** 2)
    if not e_k < e_prev:
        return False
    limit = NEWTON_HORIZON * max_periods
    y0, y1 = e0, e1
    passed = 0
    j = k
    while j <= limit:
        d = max(abs((J[0, 0] - 1.0) * y0 + J[0, 1] * y1), abs(J[1, 0] * y0 + (J[1, 1] - 1.0) * y1))
        j += m
        passed = passed + 1 if d <= tol_abs else 0
        if passed >= 2:
            return True
        y0, y1 = J[0, 0] * y0 + J[0, 1] * y1, J[1, 0] * y0 + J[1, 1] * y1
    return False


@njit(cache=True, nogil=True)
def widest_deviation(J, e0, e1):
    """The largest deviation ``J^j e`` (Euclidean) of the linearized transient, and ``j``.

    The transient from ``xs + e`` swings out before it settles when the multipliers are complex
    (the stroboscopic map rotates) or ``J`` is far from normal; its widest swing, not its start,
    is where the linear model must still hold (an in-contact orbit's transient can lose contact
    there although the map is exactly affine where it starts).
    """
    best = np.sqrt(e0 * e0 + e1 * e1)
    b0, b1 = e0, e1
    jbest = 0
    y0, y1 = e0, e1
    for j in range(1, 100000):
        y0, y1 = J[0, 0] * y0 + J[0, 1] * y1, J[1, 0] * y0 + J[1, 1] * y1
        nrm = np.sqrt(y0 * y0 + y1 * y1)
        if nrm > best:
            best = nrm
            b0, b1 = y0, y1
            jbest = j
        if nrm < 1e-3 * best:
            break
    return b0, b1, jbest


@njit(cache=True, nogil=True)
def newton_candidate(x, m, prm, w, h, table, maps, built, shift, tol, cand, c_xs, c_end, c_J, c_ps, c_pts,
                     c_res, c_rho, x_first):
    """Newton on ``P^m(x) = x`` from ``x``; a stable orbit of order ``m`` goes into slot ``m - 1``
    of the candidate arrays (``cand[m - 1] = 1``; see :func:`newton_orbit` for what each holds).

    Returns ``(found, periods)``: ``found`` is 1 for a stored stable orbit, 0 when Newton fails
    or the orbit is unstable (never the attractor the sweep reaches), -1 for a stable orbit of
    lower order (its m points not distinct: the lower order has it).
    """
    i = m - 1
    xs = c_xs[i]
    xs[0] = x[0]
    xs[1] = x[1]
    ok, res, used = newton_orbit(xs, prm, w, h, table, maps, built, shift, m, tol, c_ps[i], c_pts[i],
                                 c_end[i], c_J[i], x_first)
    cand[i] = 0
    if not ok:
        return 0, used
    rho = spectral_radius(c_J[i])
    if not rho < 1.0:
        return 0, used
    scale = 1.0 + max(abs(xs[0]), abs(xs[1]))
    for j in range(1, m):
        if max(abs(c_pts[i, j, 0] - xs[0]), abs(c_pts[i, j, 1] - xs[1])) <= DISTINCT_POINTS * scale:
            return -1, used
    c_res[i] = res
    c_rho[i] = rho
    cand[i] = 1
    return 1, used


@njit(cache=True, nogil=True)
def in_linear_region(x, x_next, xs, J, rho):
    """``|P^m(x) - xs - J (x - xs)| <= (1 - rho) |x - xs| / 2``: the map is linear about the
    orbit ``xs`` at ``x`` to well within the contraction margin (``x_next = P^m(x)``; the first
    condition of :func:`accept_newton`, also checked at every block of the shadowing)."""
    e0 = x[0] - xs[0]
    e1 = x[1] - xs[1]
    l0 = x_next[0] - xs[0] - (J[0, 0] * e0 + J[0, 1] * e1)
    l1 = x_next[1] - xs[1] - (J[1, 0] * e0 + J[1, 1] * e1)
    return np.sqrt(l0 * l0 + l1 * l1) <= 0.5 * (1.0 - rho) * np.sqrt(e0 * e0 + e1 * e1)


@njit(cache=True, nogil=True)
def shadow_transient(x, xs, J, rho, ps_orbit, m, k, tol_abs, max_periods, prm, w, h, table, maps, built,
                     shift, pstats, strobe):
    """Shadow the real transient from ``x`` (period ``k``) through its widest predicted swing.

    Every block of ``m`` periods must keep the orbit's contact structure (regimes visited and
    switch count per period, ``ps_orbit``) and follow the linear model about ``xs``, until past
    the widest swing the deviation is below ``SHADOW_FRACTION`` of it.  This is
    where a transient that loses contact later (or finds another attractor) is caught; the
    periods integrated here are the plain path's own transient (``x``, ``pstats``, ``strobe``
    advance), so declining costs nothing.  Returns ``(good, k)``.
    """
    empty = np.zeros((0, 3))
    nojac = np.zeros((0, 2))
    e0 = x[0] - xs[0]
    e1 = x[1] - xs[1]
    y0, y1, jw = widest_deviation(J, e0, e1)
    widest = np.sqrt(y0 * y0 + y1 * y1)
    i = 0
    good = True
    x_block = np.empty(2)  # the state at the start of a block of m periods
    while good:
        e0 = x[0] - xs[0]
        e1 = x[1] - xs[1]
        dev = np.sqrt(e0 * e0 + e1 * e1)
        if dev <= tol_abs or (i > jw and dev <= SHADOW_FRACTION * widest):
            break
        if k + 2 * m > max_periods:
            return False, k
        x_block[0] = x[0]
        x_block[1] = x[1]
        for j in range(m):
            # the regime record alone (numerics.steady.complete_records completes it if needed)
            rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pstats[k, PS_MASK:], empty, 0,
                       nojac)
            k += 1
            strobe[k, 0] = x[0]
            strobe[k, 1] = x[1]
            if (pstats[k - 1, PS_MASK] != ps_orbit[j, PS_MASK]
                    or pstats[k - 1, PS_EVENTS] != ps_orbit[j, PS_EVENTS]
                    or not abs(x[0]) < DIVERGENCE_BOUND):
                good = False
        if not in_linear_region(x_block, x, xs, J, rho):
            good = False
        i += 1
    return good, k


@njit(cache=True, nogil=True)
def seed_candidates(x, guess, seed_order, n_order, max_periods, prm, w, h, table, maps, built, shift, tol, cand,
                    c_xs, c_end, c_J, c_ps, c_pts, c_res, c_rho, x_first):
    """Newton from the start state before any period is integrated: order ``seed_order`` first
    (a sweep passes the previous point's period), the period-1 solve from ``guess`` when it is a
    state (else from ``x``).  Stable orbits go into the candidate slots (:func:`newton_candidate`);
    returns the periods the solves cost."""
    periods = 0
    first = 2 if seed_order == 2 and n_order >= 2 else 1
    for q in range(n_order):
        m = first if q == 0 else (2 if first == 1 else 1)
        if m > max_periods:
            break
        start = guess if m == 1 and guess.shape[0] == 2 else x
        found, used = newton_candidate(start, m, prm, w, h, table, maps, built, shift, tol, cand, c_xs, c_end,
                                       c_J, c_ps, c_pts, c_res, c_rho, x_first)
        periods += used
        if found == 1 or m == 1:
            break  # (from a period-1 start no order-2 solve: the tries after a few periods have it)
    return periods


@njit(cache=True, nogil=True)
def try_candidates(x, strobe, k, n_order, max_periods, prm, w, h, table, maps, built, shift, tol, cand, c_xs,
                   c_end, c_J, c_ps, c_pts, c_res, c_rho, x_first):
    """A Newton try at period ``k`` (one of ``NEWTON_TRIES``) from the current state ``x``, order
    1 then 2.  Returns ``(take, periods)``: ``take`` the order m of an orbit :func:`accept_newton`
    accepts at once (0: none; a stable orbit found stays in its candidate slot), ``periods`` what
    the solves cost."""
    take = 0
    periods = 0
    for m in range(1, n_order + 1):
        if k - m < 0 or k + m > max_periods:
            break
        i = m - 1
        if cand[i] == 1 and k >= 2 * m and in_linear_region(strobe[k - 2 * m], strobe[k - m],
                                                           c_xs[i], c_J[i], c_rho[i]):
            # the transient is in a stored orbit's linear region: Newton from x
            # would find that orbit again (the per-period check below covers it)
            if m == 1:
                break
            continue
        found, used = newton_candidate(x, m, prm, w, h, table, maps, built, shift, tol, cand, c_xs,
                                       c_end, c_J, c_ps, c_pts, c_res, c_rho, x_first)
        periods += used
        if found == -1:
            break  # a stable orbit of lower order: already tried
        if found == 0:
            continue
        scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
        if accept_newton(x, strobe[k - m], x_first, c_xs[i], c_J[i], c_rho[i], m, k, tol * scale,
                         max_periods):
            take = m
            break
        if m == 1 and in_linear_region(x, x_first, c_xs[i], c_J[i], c_rho[i]):
            # x is where the map is linear about a stable period-1 orbit, which
            # iterating then reaches: no period-2 attractor to look for from here
            break
    return take, periods


@njit(cache=True, nogil=True)
def tracked_candidate(strobe, k, n_order, max_periods, tol, cand, c_xs, c_J, c_rho):
    """The order m of a stored candidate orbit that :func:`accept_newton` now accepts for the
    transient (the state m periods ago, its predecessor and successor), 0 for none: the
    per-period check that takes an orbit as soon as the transient is seen approaching it."""
    for m in range(1, n_order + 1):
        i = m - 1
        if cand[i] == 1 and k >= 2 * m and k + m <= max_periods:
            scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
            if accept_newton(strobe[k - m], strobe[k - 2 * m], strobe[k], c_xs[i], c_J[i], c_rho[i], m,
                             k - m, tol * scale, max_periods):
                return m
    return 0


@njit(cache=True, nogil=True)
def adopt_candidate(m, k, x, orbit, pstats, c_xs, c_end, c_ps, c_pts, c_res, c_rho):
    """Take the stored period-``m`` orbit as the steady state after the transient was shadowed to
    period ``k``: its period records into ``pstats[k:k + m]``, its end state into ``x``, its
    stroboscopic points into ``orbit`` (``orbit[j]`` the state j periods before the end).
    Returns ``(residual, rho)``: the orbit's closing error (relative) and its monodromy's
    spectral radius."""
    i = m - 1
    scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
    for j in range(m):
        for q in range(NPS):
            pstats[k + j, q] = c_ps[i, j, q]
    x[0] = c_end[i, 0]
    x[1] = c_end[i, 1]
    orbit[0, 0] = c_end[i, 0]
    orbit[0, 1] = c_end[i, 1]
    for j in range(1, m):
        orbit[j, 0] = c_pts[i, m - j, 0]
        orbit[j, 1] = c_pts[i, m - j, 1]
    if m == 1:
        residual = c_res[i]
    else:
        residual = max(abs(c_pts[i, 1, 0] - c_xs[i, 0]), abs(c_pts[i, 1, 1] - c_xs[i, 1])) / scale
    return residual, c_rho[i]
