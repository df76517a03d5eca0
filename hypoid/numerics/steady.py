"""Steady state at one frequency, detected from stroboscopic samples, and the sweep loop.

The state is sampled once per mesh period.  Periodicity of order m (in mesh cycles) is declared
when two consecutive samples agree with the samples m periods earlier, within ``ss_tol``
(relative to 1 + |x|), after at least ``min_periods``.  Points whose samples never agree within
``max_periods`` are reported as not converged (period 0), with statistics over the last
``window_periods`` periods.

Shortcut for always-in-contact points: there the period map is affine, ``x -> Phi x + c``, and
its fixed point is the periodic orbit.  It is taken only when provably equivalent to iterating:
the orbit through the fixed point stays in contact with a margin larger than a bound on the
transient's excursion from it (``max_j |Phi^j e| * max_n |row 0 of the partial maps|``).

Newton acceleration (``S_ACCELERATE``, RK4 only): the shooting equation ``P^m(x) = x``
(m = 1, 2) is solved by Newton with the exact Jacobian of the period map
(:func:`~hypoid.numerics.rk4.rk4_period`'s Jacobian option) from the start state (in a
sweep, the previous frequency's orbit; told its period and, on a period-1 branch, started from
the orbit extrapolated from the two points before) and again after ``NEWTON_TRIES`` transient
periods.  A stable orbit found is kept and every further period of the transient is checked
against it.
The orbit replaces iterating only when it is stable, the current state lies where the map is
linear about it to within the contraction margin, the transient is approaching it, the
linearized transient would pass the stroboscopic test well within ``max_periods``, and the real
transient, shadowed through its widest predicted swing, keeps the orbit's contact structure.
Otherwise the stroboscopic loop simply carries on; with ``S_ACCELERATE`` off it is the only path.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import (ETA, NCOEF, TP, coefficient_table, coefficients, grid_phases, mesh_force,
                                      regime_of)
from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP, impact_from_mask
from hypoid.numerics.dopri5 import dp5_period
from hypoid.numerics.period_stats import NPS, PS_EVENTS, PS_MASK, PS_PMAX, PS_PMIN, window_statistics
from hypoid.numerics.period_table import build_affine_maps
from hypoid.numerics.regimes import regime_bit
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.runge_kutta import controller
from hypoid.numerics.tangent import (
    BURN,
    MOTION_DIVERGED,
    classify_motion,
    exponent_estimate,
    orbit_exponent,
    spectral_radius,
    state_growth,
    tangent_step,
)
from hypoid.numerics.tableau import DOPRI5, DP_A, DP_B, DP_C, DP_E, DP_P, RK4_A, RK4_B, RK4_C

# dp5_period reuses the last stage as the next first one (FSAL): only valid for such a tableau.
if not DOPRI5.fsal:
    raise RuntimeError("dp5_period needs an FSAL tableau")
#: Its step-size controller, from the tableau's error order.
DP_CTRL = controller(DOPRI5.error_order)

# Solver settings array (flat float64, one documented order).
(S_METHOD, S_STEPS, S_RTOL, S_ATOL, S_SS_TOL, S_MIN_PERIODS, S_MAX_PERIODS, S_MAX_ORDER,
 S_WINDOW, S_SHORTCUT, S_HMAX_DIV, S_ACCELERATE, S_SAMPLES, S_LYAPUNOV, S_LYAPUNOV_TOL) = range(15)
NSETTINGS = 15
METHOD_RK4, METHOD_DOPRI5 = 0, 1

# Per-point statistics array.
(ST_FD_STD, ST_FD_MEAN, ST_FD_MIN, ST_FD_MAX, ST_P_MIN, ST_P_MAX, ST_IMPACT, ST_PERIOD,
 ST_TRANSIENT, ST_CONVERGED, ST_LFD_MEAN, ST_STATUS, ST_SWITCHES, ST_RESIDUAL, ST_LYAPUNOV,
 ST_LYAPUNOV_ERROR, ST_MOTION) = range(17)
NSTAT = 17
STAT_NAMES = ("fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max", "impact", "period",
              "transient_periods", "converged", "lfd_mean", "status", "switches_per_period",
              "residual", "lyapunov", "lyapunov_error", "motion")
STATUS_OK, STATUS_NOT_CONVERGED, STATUS_DIVERGED = 0, 1, 2
#: |p| beyond this (in half-backlash units) is a blow-up, not a response.
DIVERGENCE_BOUND = 1e6
#: Stroboscopic points of a period-m orbit closer than this (relative) count as one point.
DISTINCT_POINTS = 1e-6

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
def steps_per_period(w, n_min):
    """Grid steps per mesh period: ``n_min`` for w >= 1, more below so h <= 2 pi / n_min."""
    return int(n_min) * max(1, int(np.ceil(1.0 / w - 1e-12)))


@njit(cache=True, nogil=True)
def affine_period_map(maps_r):
    """Period map ``(Phi, c)`` of one regime and the largest row-0 norm of the partial maps."""
    a00, a01, a10, a11, c0, c1 = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
    row0 = 1.0
    for n in range(maps_r.shape[0]):
        m = maps_r[n]
        b00 = m[0] * a00 + m[1] * a10
        b01 = m[0] * a01 + m[1] * a11
        b10 = m[2] * a00 + m[3] * a10
        b11 = m[2] * a01 + m[3] * a11
        d0 = m[0] * c0 + m[1] * c1 + m[4]
        d1 = m[2] * c0 + m[3] * c1 + m[5]
        a00, a01, a10, a11, c0, c1 = b00, b01, b10, b11, d0, d1
        nr = abs(a00) + abs(a01)
        if nr > row0:
            row0 = nr
    return a00, a01, a10, a11, c0, c1, row0


@njit(cache=True, nogil=True)
def transient_excursion(a00, a01, a10, a11, e0, e1):
    """max over j >= 0 of |Phi^j e|_inf (the transient's stroboscopic deviation)."""
    best = max(abs(e0), abs(e1))
    x0, x1 = e0, e1
    for _ in range(100000):
        y0 = a00 * x0 + a01 * x1
        y1 = a10 * x0 + a11 * x1
        x0, x1 = y0, y1
        nrm = max(abs(x0), abs(x1))
        if nrm > best:
            best = nrm
        if nrm < 1e-6 * best or nrm < 1e-300:
            break
    return best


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
            rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pstats[k], empty, 0, nojac)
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
def contact_fixed_point(x, r, prm, w, h, table, maps, built, shift, tol, ps, xs, phi):
    """The periodic orbit of contact regime ``r`` (+-1), if iterating from ``x`` provably reaches it.

    In one regime the period map is affine, ``x -> Phi x + c``; its fixed point ``xs`` (returned
    in ``xs`` after one verifying period, whose record is ``ps``) is the orbit.  It is what the
    stroboscopic loop would converge to from ``x`` when the orbit stays in regime ``r`` over the
    whole period (``ps``'s mask) with a margin larger than the transient's largest excursion in
    p, ``max_j |Phi^j e| * max_n |row 0 of the partial maps|`` (``e = x - xs``): then every
    period of the transient is in regime ``r`` too.  Returns the verifying period's closing
    error (relative), or ``inf`` when the test fails; ``phi`` (2x2) receives ``Phi``, the
    orbit's monodromy.
    """
    if built[r + 1] == 0:
        build_affine_maps(table, h, r, prm, RK4_A, RK4_B, RK4_C, maps[r + 1])
        built[r + 1] = 1
    a00, a01, a10, a11, c0, c1, row0 = affine_period_map(maps[r + 1])
    det = (1.0 - a00) * (1.0 - a11) - a01 * a10
    if not abs(det) > 1e-12:
        return np.inf
    phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1] = a00, a01, a10, a11
    xs0 = ((1.0 - a11) * c0 + a01 * c1) / det
    xs1 = (a10 * c0 + (1.0 - a00) * c1) / det
    bound = row0 * transient_excursion(a00, a01, a10, a11, x[0] - xs0, x[1] - xs1)
    xs[0] = xs0
    xs[1] = xs1
    rk4_period(xs, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps, np.zeros((0, 3)), 0,
               np.zeros((0, 2)))
    if r == 1:
        margin = ps[PS_PMIN] - 1.0
    else:
        margin = -1.0 - ps[PS_PMAX]
    scale = 1.0 + max(abs(xs0), abs(xs1))
    dev = max(abs(xs[0] - xs0), abs(xs[1] - xs1)) / scale
    if int(ps[PS_MASK]) == regime_bit(r) and margin > bound and dev <= tol:
        return dev
    return np.inf


@njit(cache=True, nogil=True)
def adopt_contact_fixed_point(phi, xs, x, orbit, Jt):
    """Take the contact regime's fixed point ``xs`` (from :func:`contact_fixed_point`, its period
    map's linear part ``phi``) as the steady orbit: the state, the orbit's one point and the
    monodromy; returns the monodromy's spectral radius."""
    Jt[0, 0], Jt[0, 1], Jt[1, 0], Jt[1, 1] = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
    x[0] = xs[0]
    x[1] = xs[1]
    orbit[0, 0] = xs[0]
    orbit[0, 1] = xs[1]
    return spectral_radius(Jt)


@njit(cache=True, nogil=True)
def solve_frequency(prm, w, x0, settings, n_record):
    """Steady response at frequency ``w`` from start state ``x0``.

    Returns ``(stats, x_end, record)``; ``record`` holds ``(p, v, Fd)`` on the uniform grid of
    ``n_record`` further steady periods (``n_record * N + 1`` rows).
    """
    return solve_frequency_sampled(prm, w, x0, settings, n_record, np.empty((0, 2)), np.empty((0, 2)), 1,
                                   np.empty(0))


@njit(cache=True, nogil=True)
def fill_samples(samples, orbit, m):
    """Stroboscopic samples of a steady period-``m`` orbit: ``orbit[i]`` is the state ``i``
    periods before the end, so ``samples[K - 1 - i] = orbit[i mod m]`` (the steady orbit at
    t = kT for the last K periods; its m points repeat)."""
    n = samples.shape[0]
    for i in range(n):
        samples[n - 1 - i, 0] = orbit[i % m, 0]
        samples[n - 1 - i, 1] = orbit[i % m, 1]


@njit(cache=True, nogil=True)
def solve_frequency_sampled(prm, w, x0, settings, n_record, samples, phases, seed_order, guess):
    """:func:`solve_frequency` that also fills ``samples`` (``(K, 2)``, K >= 0): the state
    ``(p, p')`` at the ends of the last K mesh periods of the steady window, oldest first, the
    last row the end state.  ``phases`` is :func:`~hypoid.numerics.equation.grid_phases` of this
    frequency's step count when the caller has it (a sweep keeps it while N stays the same), or
    any array of another length to have it computed here.  ``seed_order`` is the order m the
    first Newton solve (from ``x0``) tries first: a sweep passes the previous point's period, so
    a period-2 branch is not first solved for the period-1 orbit (a coexisting stable one at
    Tp 0.99, which the transient is not approaching); ``guess`` (2,), where that solve of the
    period-1 orbit starts (a sweep extrapolates the two points before), or empty for ``x0``.
    Both only move Newton's work, never what is accepted.

    At a converged point of period m the window is the orbit itself, so the samples are its m
    stroboscopic points continued periodically (no extra integration: the test that declared
    the point periodic bounds their change over m periods by ``ss_tol``).  At a point that
    does not converge they are the last K period ends actually integrated, a cloud for a
    non-periodic response; NaN where fewer periods exist, and at a diverged point.
    """
    method = int(settings[S_METHOD])
    n_steps = steps_per_period(w, settings[S_STEPS])
    period = 2.0 * np.pi / w
    h = period / n_steps
    shift = (1.0 + prm[ETA]) * prm[TP]
    tol = settings[S_SS_TOL]
    min_periods = int(settings[S_MIN_PERIODS])
    max_periods = int(settings[S_MAX_PERIODS])
    max_order = int(settings[S_MAX_ORDER])
    shortcut = settings[S_SHORTCUT] > 0.0 and method == METHOD_RK4
    rtol = settings[S_RTOL]
    atol = settings[S_ATOL]
    hmax = min(period, 2.0 * np.pi) / settings[S_HMAX_DIV]

    if method == METHOD_RK4:
        if phases.shape[0] != 2 * n_steps:
            phases = grid_phases(n_steps)
        table = np.empty((2 * n_steps + 1, NCOEF))
        coefficient_table(w, prm, phases, table)
    else:
        table = np.zeros((1, 6))
    # a regime's maps are built on first use (``built``), so they need no zero fill
    maps = np.empty((3, n_steps if method == METHOD_RK4 else 1, 6))
    built = np.zeros(3, dtype=np.int64)
    hs = np.zeros(2)
    empty = np.zeros((0, 3))
    nojac = np.zeros((0, 2))  # a local, not a global: numba freezes globals read-only

    strobe = np.empty((max_periods + 1, 2))
    pstats = np.empty((max_periods + 1, NPS))
    x = x0.copy()
    strobe[0, 0] = x[0]
    strobe[0, 1] = x[1]
    stats = np.full(NSTAT, np.nan)
    status = STATUS_NOT_CONVERGED
    order = 0
    k = 0
    win_lo = 0
    win_hi = 0
    last_try = -1000
    residual = np.nan
    xv = np.empty(2)
    accelerate = settings[S_ACCELERATE] > 0.0 and method == METHOD_RK4
    n_try = 0
    newton_periods = 0
    x_first = np.empty(2)
    # Stable Newton orbits not (yet) accepted, one slot per order m (newton_candidate): every
    # further period of the transient is checked against them, so a transient that was not
    # yet approaching at the Newton try is taken as soon as it is, without solving again.
    cand = np.zeros(NEWTON_MAX_ORDER, dtype=np.int64)
    c_xs = np.empty((NEWTON_MAX_ORDER, 2))
    c_end = np.empty((NEWTON_MAX_ORDER, 2))
    c_J = np.empty((NEWTON_MAX_ORDER, 2, 2))
    c_ps = np.empty((NEWTON_MAX_ORDER, NEWTON_MAX_ORDER, NPS))
    c_pts = np.empty((NEWTON_MAX_ORDER, NEWTON_MAX_ORDER, 2))
    c_res = np.empty(NEWTON_MAX_ORDER)
    c_rho = np.empty(NEWTON_MAX_ORDER)
    n_order = min(NEWTON_MAX_ORDER, max_order)
    # the steady orbit's stroboscopic points, orbit[i] = the state i periods before the end
    orbit = np.empty((max(max_order, NEWTON_MAX_ORDER), 2))
    # Tangent dynamics (numerics/tangent.py) over the last n_lyap periods (+ BURN) that the loop
    # integrates: a point that never converges gets its exponent from the periods it ran anyway
    n_lyap = int(settings[S_LYAPUNOV]) if method == METHOD_RK4 else 0
    tan_start = max(max_periods - n_lyap - BURN, 0) if n_lyap > 0 else max_periods + 1
    tan_first = -1  # first period of the current unbroken tangent run
    growth = np.zeros(max_periods + 1)
    Jt = np.eye(2)
    vt = np.full(2, np.sqrt(0.5))
    rho_orbit = np.nan  # spectral radius of the steady orbit's monodromy, where a path has it
    Jp = np.empty((2, 2))  # the contact regime's period map (affine part) where it is solved
    r0 = regime_of(x[0])
    if shortcut and r0 != 0:
        # Starting in contact (a sweep continuing along an in-contact branch): the transient from
        # x stays in contact whenever the fixed point's margin covers its whole excursion, which
        # the test includes from its very first period, so no period needs integrating first.
        # If the test fails, the loop below runs (and tests again after one period) as always.
        dev = contact_fixed_point(x, r0, prm, w, h, table, maps, built, shift, tol, pstats[0], xv, Jp)
        if dev <= tol:
            rho_orbit = adopt_contact_fixed_point(Jp, xv, x, orbit, Jt)
            residual, order, status = dev, 1, STATUS_OK
            win_lo, win_hi = k, k + 1
            stats[ST_TRANSIENT] = k
    if accelerate and status != STATUS_OK:
        # In a sweep the start state is the previous frequency's orbit, close to this one's
        # when the branch goes on: solving from it at once lets the per-period check take the
        # orbit as soon as the transient is seen approaching it (period 2 and on).
        first = 2 if seed_order == 2 and n_order >= 2 else 1
        for q in range(n_order):
            m = first if q == 0 else (2 if first == 1 else 1)
            if m > max_periods:
                break
            start = guess if m == 1 and guess.shape[0] == 2 else x
            found, used = newton_candidate(start, m, prm, w, h, table, maps, built, shift, tol, cand, c_xs, c_end,
                                           c_J, c_ps, c_pts, c_res, c_rho, x_first)
            newton_periods += used
            if found == 1 or m == 1:
                break  # (from a period-1 start no order-2 solve: the tries after a few periods have it)
    while k < max_periods and status != STATUS_OK:
        if method == METHOD_RK4:
            tangent = k >= tan_start
            rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pstats[k], empty, 0,
                       Jt if tangent else nojac)
            if tangent:
                if tan_first < 0:
                    tan_first = k
                growth[k] = tangent_step(Jt, vt)
        else:
            dp5_period(x, prm, w, shift, hs, rtol, atol, hmax, DP_A, DP_B, DP_C, DP_E, DP_P, DP_CTRL,
                       pstats[k], empty, 0, 0)
        k += 1
        strobe[k, 0] = x[0]
        strobe[k, 1] = x[1]
        if not (np.isfinite(x[0]) and np.isfinite(x[1])) or abs(x[0]) > DIVERGENCE_BOUND:
            status = STATUS_DIVERGED
            break
        mask = int(pstats[k - 1, PS_MASK])
        if shortcut and k - last_try >= 16 and (mask == 1 or mask == 4):
            last_try = k
            dev = contact_fixed_point(x, 1 if mask == 1 else -1, prm, w, h, table, maps, built, shift,
                                      tol, pstats[k], xv, Jp)
            if dev <= tol:
                rho_orbit = adopt_contact_fixed_point(Jp, xv, x, orbit, Jt)
                residual, order, status = dev, 1, STATUS_OK
                win_lo, win_hi = k, k + 1
                stats[ST_TRANSIENT] = k
                break
        if accelerate:
            take = 0  # the order m of a candidate accepted at this period
            if n_try < len(NEWTON_TRIES) and k >= NEWTON_TRIES[n_try]:
                while n_try < len(NEWTON_TRIES) and NEWTON_TRIES[n_try] <= k:
                    n_try += 1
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
                    newton_periods += used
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
            if take == 0 and k < tan_start:
                # (not inside the tangent window: a declined shadowing there would cut the run
                # of tangent periods a point that never settles takes its exponent from)
                for m in range(1, n_order + 1):
                    i = m - 1
                    if cand[i] == 1 and k >= 2 * m and k + m <= max_periods:
                        scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
                        if accept_newton(strobe[k - m], strobe[k - 2 * m], strobe[k], c_xs[i], c_J[i], c_rho[i], m,
                                         k - m, tol * scale, max_periods):
                            take = m
                            break
            if take > 0:
                m = take
                i = m - 1
                scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
                k_before = k
                good, k = shadow_transient(x, c_xs[i], c_J[i], c_rho[i], c_ps[i], m, k, tol * scale, max_periods,
                                           prm, w, h, table, maps, built, shift, pstats, strobe)
                if good:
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
                    rho_orbit = c_rho[i]
                    order = m
                    win_lo = k
                    win_hi = k + m
                    status = STATUS_OK
                    stats[ST_TRANSIENT] = k + newton_periods - m
                    break
                # declined (the transient leaves the orbit's contact structure or its linear
                # model): the candidate is dropped; a later Newton try may find it again
                cand[i] = 0
                if k != k_before:
                    tan_first = -1  # the shadowing periods ran without the tangent: restart it
        if k >= min_periods:
            scale = 1.0 + max(abs(x[0]), abs(x[1]))
            for m in range(1, max_order + 1):
                if k - 1 - m < 0:
                    break
                d1 = max(abs(strobe[k, 0] - strobe[k - m, 0]), abs(strobe[k, 1] - strobe[k - m, 1]))
                d2 = max(abs(strobe[k - 1, 0] - strobe[k - 1 - m, 0]),
                         abs(strobe[k - 1, 1] - strobe[k - 1 - m, 1]))
                if m == 1:
                    residual = d1 / scale
                if d1 <= tol * scale and d2 <= tol * scale:
                    # A slowly converging period-1 transient that rotates (complex multipliers)
                    # can return close to itself after m periods; a period-m orbit must visit
                    # m clearly distinct stroboscopic points.
                    distinct = True
                    for j in range(1, m):
                        dj = max(abs(strobe[k, 0] - strobe[k - j, 0]), abs(strobe[k, 1] - strobe[k - j, 1]))
                        if dj <= DISTINCT_POINTS * scale:
                            distinct = False
                    if distinct:
                        order = m
                        break
            if order > 0:
                for j in range(order):
                    orbit[j, 0] = strobe[k - j, 0]
                    orbit[j, 1] = strobe[k - j, 1]
                win_lo = k - order
                win_hi = k
                status = STATUS_OK
                stats[ST_TRANSIENT] = k - order
                break
    if status == STATUS_NOT_CONVERGED:
        nwin = min(int(settings[S_WINDOW]), k)
        win_lo = k - nwin
        win_hi = k
        stats[ST_TRANSIENT] = k - nwin
    lam = np.nan
    lam_err = np.nan
    if n_lyap > 0 and status == STATUS_OK:
        if not np.isfinite(rho_orbit):
            # detected by the stroboscopic test: the monodromy over the orbit's m periods
            xv[0] = x[0]
            xv[1] = x[1]
            Jt[0, 0], Jt[0, 1], Jt[1, 0], Jt[1, 1] = 1.0, 0.0, 0.0, 1.0
            ps1 = np.empty(NPS)
            for _ in range(order):
                rk4_period(xv, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps1, empty, 0, Jt)
            rho_orbit = spectral_radius(Jt)
        lam = orbit_exponent(rho_orbit, order, period)
        lam_err = 0.0
    tan_mask = 0
    swell = np.nan  # growth rate of the state's own envelope over the tangent window
    if n_lyap > 0 and status == STATUS_NOT_CONVERGED and tan_first >= 0:
        lam, lam_err = exponent_estimate(growth, tan_first + BURN, k, period)
        swell = state_growth(strobe, tan_first + BURN, k, period)
        for j in range(tan_first + BURN, k):
            tan_mask |= int(pstats[j, PS_MASK])
    stats[ST_LYAPUNOV] = lam
    stats[ST_LYAPUNOV_ERROR] = lam_err
    stats[ST_MOTION] = classify_motion(status == STATUS_OK, status == STATUS_DIVERGED, lam, lam_err,
                                       settings[S_LYAPUNOV_TOL] if n_lyap > 0 else 0.0,
                                       tan_mask == BIT_DRIVE or tan_mask == BIT_BACK or tan_mask == BIT_GAP, swell)
    if stats[ST_MOTION] == MOTION_DIVERGED:
        # growing without bound at its settled exponent (tangent.state_growth), only slower than
        # the blow-up bound catches within max_periods: flagged and restarted like a blow-up
        # (the exponent stays: it is the rate of the growth)
        status = STATUS_DIVERGED
    stats[ST_STATUS] = status
    stats[ST_PERIOD] = order
    stats[ST_CONVERGED] = 1.0 if status == STATUS_OK else 0.0
    stats[ST_RESIDUAL] = residual
    if status == STATUS_OK:
        fill_samples(samples, orbit, order)
    else:
        n_s = samples.shape[0]
        for i in range(n_s):
            j = k - i
            ok = status == STATUS_NOT_CONVERGED and j >= 0
            samples[n_s - 1 - i, 0] = strobe[j, 0] if ok else np.nan
            samples[n_s - 1 - i, 1] = strobe[j, 1] if ok else np.nan
    if status == STATUS_DIVERGED:
        stats[ST_IMPACT] = 0
        stats[ST_TRANSIENT] = k
        return stats, x, np.zeros((0, 3))
    (stats[ST_FD_STD], stats[ST_FD_MEAN], stats[ST_FD_MIN], stats[ST_FD_MAX], stats[ST_P_MIN],
     stats[ST_P_MAX], mask, stats[ST_SWITCHES], stats[ST_LFD_MEAN]) = window_statistics(
        pstats, win_lo, win_hi, period, shift)
    stats[ST_IMPACT] = impact_from_mask(mask)

    if n_record <= 0:
        return stats, x, np.zeros((0, 3))
    rec = np.empty((n_record * n_steps + 1, 3))
    xr = x.copy()
    ps = np.empty(NPS)
    for j in range(n_record):
        if method == METHOD_RK4:
            rk4_period(xr, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps, rec, j * n_steps, nojac)
        else:
            dp5_period(xr, prm, w, shift, hs, rtol, atol, hmax, DP_A, DP_B, DP_C, DP_E, DP_P, DP_CTRL,
                       ps, rec, j * n_steps, n_steps)
    c, F, kk, dk, L, dL = coefficients(0.0, w, prm)
    rr = regime_of(xr[0])
    rec[n_record * n_steps, 0] = xr[0]
    rec[n_record * n_steps, 1] = xr[1]
    rec[n_record * n_steps, 2] = mesh_force(xr[0], xr[1], rr, kk, prm)
    return stats, x, rec


@njit(cache=True, nogil=True)
def sweep_branch(prm, frequencies, x0, settings):
    """Solve the frequencies in the given order, each from the previous end state.

    A diverged point restarts the next one from the static deflection (so one blow-up does not
    poison the branch).  Returns ``(stats[n, NSTAT], end_states[n, 2], samples[n, K, 2])``
    with K = ``settings[S_SAMPLES]`` stroboscopic samples per point
    (:func:`solve_frequency_sampled`).
    """
    return sweep_branch_after(prm, frequencies, x0, settings, np.empty(0), np.empty((0, NSTAT)), np.empty((0, 2)))


@njit(cache=True, nogil=True)
def sweep_branch_after(prm, frequencies, x0, settings, prev_w, prev_stats, prev_ends):
    """:func:`sweep_branch` continuing a branch after the points ``prev_w`` (frequencies, in sweep
    order; up to the last two are read) with their ``prev_stats`` rows and ``prev_ends`` states, as
    if one call had swept them all: a sweep in chunks (progress) gives the same result as one in
    a single call, since each point's first Newton solve is seeded from the two points before.
    ``x0`` is the start state (normally ``prev_ends[-1]``, or the static state after a diverged
    point).  Returns the new points' ``(stats, end_states, samples)``."""
    k = min(2, prev_w.shape[0])
    n = frequencies.shape[0]
    w_all = np.empty(k + n)
    out = np.empty((k + n, NSTAT))
    ends = np.empty((k + n, 2))
    for j in range(k):
        w_all[j] = prev_w[prev_w.shape[0] - k + j]
        out[j] = prev_stats[prev_stats.shape[0] - k + j]
        ends[j] = prev_ends[prev_ends.shape[0] - k + j]
    for j in range(n):
        w_all[k + j] = frequencies[j]
    samples = np.empty((n, int(settings[S_SAMPLES]), 2))
    x = x0.copy()
    phases = np.empty((0, 2))  # grid_phases of the current step count, shared while it holds
    guess = np.empty(2)
    none = np.empty(0)
    for i in range(k, k + n):
        n_steps = steps_per_period(w_all[i], settings[S_STEPS])
        if settings[S_METHOD] == METHOD_RK4 and phases.shape[0] != 2 * n_steps:
            phases = grid_phases(n_steps)
        # the first Newton solve is told the previous point's period, and starts from the orbit
        # extrapolated from the two points before when both are period-1 orbits of one impact type
        # (an end state is the orbit's point at t = 0 mod T, so the two are comparable)
        order = int(out[i - 1, ST_PERIOD]) if i > 0 and out[i - 1, ST_STATUS] == STATUS_OK else 1
        extrapolate = (i >= 2 and order == 1 and out[i - 2, ST_STATUS] == STATUS_OK and out[i - 2, ST_PERIOD] == 1
                       and out[i - 1, ST_IMPACT] == out[i - 2, ST_IMPACT])
        if extrapolate:
            dw = w_all[i - 1] - w_all[i - 2]
            f = (w_all[i] - w_all[i - 1]) / dw if dw != 0.0 else 0.0
            extrapolate = 0.0 < f <= 2.0  # (a grid with steps of one sign and size, near enough)
            guess[0] = ends[i - 1, 0] + f * (ends[i - 1, 0] - ends[i - 2, 0])
            guess[1] = ends[i - 1, 1] + f * (ends[i - 1, 1] - ends[i - 2, 1])
        st, xe, _ = solve_frequency_sampled(prm, w_all[i], x, settings, 0, samples[i - k], phases, order,
                                            guess if extrapolate else none)
        out[i] = st
        ends[i, 0] = xe[0]
        ends[i, 1] = xe[1]
        if st[ST_STATUS] == STATUS_DIVERGED:
            x[0] = 1.0 + (1.0 + prm[ETA]) * prm[TP]
            x[1] = 0.0
        else:
            x[0] = xe[0]
            x[1] = xe[1]
    return out[k:], ends[k:], samples
