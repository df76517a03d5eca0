"""Steady state at one frequency, detected from stroboscopic samples.

The state is sampled once per mesh period.  Periodicity of order m (in mesh cycles) is declared
when two consecutive samples agree with the samples m periods earlier, within ``ss_tol``
(relative to 1 + |x|), after at least ``min_periods``.  Points whose samples never agree within
``max_periods`` are reported as not converged (period 0), with statistics over the last
``window_periods`` periods.

Two shortcuts replace iterating, each only where it reaches what iterating would: the affine
fixed point of an always-in-contact point (:mod:`hypoid.numerics.contact_shortcut`) and the
Newton solution of the shooting equation, accepted for a stable orbit the transient is seen to
approach (:mod:`hypoid.numerics.newton_shooting`).  Otherwise the stroboscopic loop simply
carries on.  The arrays the solver reads and fills are laid out in
:mod:`hypoid.numerics.solver_layout`; the branch sweep that calls it frequency after frequency is
:mod:`hypoid.numerics.branch_sweep`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.contact_shortcut import (CO_NONE, CO_STATE, NCO, adopt_contact_fixed_point, contact_fixed_point,
                                              contact_fixed_point_of)
from hypoid.numerics.dopri5 import DP_CTRL, dp5_period
from hypoid.numerics.equation import ETA, NUNIT, TP, coefficients, mesh_force, regime_of
from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP, impact_from_mask
from hypoid.numerics.newton_shooting import (NEWTON_MAX_ORDER, NEWTON_TRIES, adopt_candidate, seed_candidates,
                                             shadow_transient, tracked_candidate, try_candidates)
from hypoid.numerics.period_stats import NPS, PS_MASK, window_statistics
from hypoid.numerics.period_table import frequency_table, steps_per_period, unit_table
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.solver_layout import (
    DISTINCT_POINTS,
    DIVERGENCE_BOUND,
    METHOD_RK4,
    NSTAT,
    STATUS_DIVERGED,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
    ST_CONVERGED,
    ST_FD_MAX,
    ST_FD_MEAN,
    ST_FD_MIN,
    ST_FD_STD,
    ST_IMPACT,
    ST_LFD_MEAN,
    ST_LYAPUNOV,
    ST_LYAPUNOV_ERROR,
    ST_MOTION,
    ST_PERIOD,
    ST_P_MAX,
    ST_P_MIN,
    ST_RESIDUAL,
    ST_STATUS,
    ST_SWITCHES,
    ST_TRANSIENT,
    S_ACCELERATE,
    S_ATOL,
    S_HMAX_DIV,
    S_LYAPUNOV,
    S_LYAPUNOV_TOL,
    S_MAX_ORDER,
    S_MAX_PERIODS,
    S_METHOD,
    S_MIN_PERIODS,
    S_RTOL,
    S_SHORTCUT,
    S_SS_TOL,
    S_STEPS,
    S_WINDOW,
)
from hypoid.numerics.tableau import DP_A, DP_B, DP_C, DP_E, DP_P, RK4_A, RK4_B, RK4_C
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


@njit(cache=True, nogil=True)
def solve_frequency(prm, w, x0, settings, n_record):
    """Steady response at frequency ``w`` from start state ``x0``.

    Returns ``(stats, x_end, record)``; ``record`` holds ``(p, v, Fd)`` on the uniform grid of
    ``n_record`` further steady periods (``n_record * N + 1`` rows).
    """
    stats, x_end, record, _ = solve_frequency_sampled(prm, w, x0, settings, n_record, np.empty((0, 2)),
                                                      np.empty((0, NUNIT)), 1, np.empty(0), np.empty(0))
    return stats, x_end, record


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
def stroboscopic_order(strobe, k, scale, tol, max_order, residual):
    """The stroboscopic test at period ``k``: ``(order, residual)``, ``order`` the smallest m whose
    last two samples agree with those m periods earlier within ``tol * scale`` at m distinct points
    (0 for none), ``residual`` the period-1 change over ``scale`` (the one passed in where no
    m = 1 test fits in the samples)."""
    order = 0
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
    return order, residual


@njit(cache=True, nogil=True)
def monodromy_radius(x, order, prm, w, h, table, maps, built, shift, xv, Jt):
    """Spectral radius of the monodromy of the period-``order`` orbit through ``x``, integrated
    over its periods (``xv``, ``Jt``: scratch)."""
    empty = np.zeros((0, 3))
    xv[0] = x[0]
    xv[1] = x[1]
    Jt[0, 0], Jt[0, 1], Jt[1, 0], Jt[1, 1] = 1.0, 0.0, 0.0, 1.0
    ps1 = np.empty(NPS)
    for _ in range(order):
        rk4_period(xv, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps1, empty, 0, Jt)
    return spectral_radius(Jt)


@njit(cache=True, nogil=True)
def tangent_window_exponent(growth, strobe, pstats, lo, hi, period):
    """A point that does not settle: ``(lam, lam_err, swell, mask)``, its exponent from the tangent
    growth over periods ``lo:hi`` (:func:`~hypoid.numerics.tangent.exponent_estimate`), the
    growth rate of the state's own envelope there and the regimes visited."""
    lam, lam_err = exponent_estimate(growth, lo, hi, period)
    swell = state_growth(strobe, lo, hi, period)
    tan_mask = 0
    for j in range(lo, hi):
        tan_mask |= int(pstats[j, PS_MASK])
    return lam, lam_err, swell, tan_mask


@njit(cache=True, nogil=True)
def fill_unsettled_samples(samples, strobe, k, integrated):
    """Stroboscopic samples of a point that did not settle: the last K period ends integrated,
    ``strobe[k - K + 1 .. k]``, where ``integrated`` (not converged) and they exist; NaN elsewhere
    (a diverged point)."""
    n_s = samples.shape[0]
    for i in range(n_s):
        j = k - i
        ok = integrated and j >= 0
        samples[n_s - 1 - i, 0] = strobe[j, 0] if ok else np.nan
        samples[n_s - 1 - i, 1] = strobe[j, 1] if ok else np.nan


@njit(cache=True, nogil=True)
def complete_records(pstats, full_row, strobe, lo, hi, prm, w, h, table, maps, built, shift):
    """Give the periods ``lo <= j < hi`` whose record is the regime record alone
    (``full_row[j]`` False) their whole record, integrating each again from its start state
    ``strobe[j]``: the same RK4 period bit for bit, since the record only observes it."""
    empty = np.zeros((0, 3))
    nojac = np.zeros((0, 2))
    xr = np.empty(2)
    for j in range(lo, hi):
        if not full_row[j]:
            xr[0] = strobe[j, 0]
            xr[1] = strobe[j, 1]
            rk4_period(xr, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pstats[j], empty, 0, nojac)
            full_row[j] = True


@njit(cache=True, nogil=True)
def record_periods(x, n_record, n_steps, method, prm, w, h, table, maps, built, shift, hs, rtol, atol, hmax):
    """``(p, v, Fd)`` on the uniform grid of ``n_record`` further periods from the steady state
    ``x`` (``n_record * N + 1`` rows; ``x`` itself is left as it is)."""
    nojac = np.zeros((0, 2))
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
    return rec


@njit(cache=True, nogil=True)
def solve_frequency_sampled(prm, w, x0, settings, n_record, samples, unit, seed_order, guess, contact):
    """:func:`solve_frequency` that also fills ``samples`` (``(K, 2)``, K >= 0): the state
    ``(p, p')`` at the ends of the last K mesh periods of the steady window, oldest first, the
    last row the end state.  ``unit`` is :func:`~hypoid.numerics.period_table.unit_table` of this
    frequency's step count when the caller has it, or any array of another length to have it
    computed here if needed; the one used (or ``unit`` itself, when no period was integrated) is
    returned as a fourth value, for the next frequency (a sweep keeps it while N stays the same).
    ``seed_order`` is the order m the first Newton solve (from ``x0``) tries first: a sweep
    passes the previous point's period, so a period-2 branch is not first solved for the
    period-1 orbit (a coexisting stable one at Tp 0.99, which the transient is not approaching);
    ``guess`` (2,), where that solve of the period-1 orbit starts (a sweep extrapolates the two
    points before), or empty for ``x0``.  Both only move Newton's work, never what is accepted.
    ``contact``: this frequency's drive-contact orbit as
    :func:`~hypoid.numerics.contact_shortcut.contact_orbit` data, or an empty array to have it
    computed here when wanted (the same numbers either way).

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

    hs = np.zeros(2)
    empty = np.zeros((0, 3))
    nojac = np.zeros((0, 2))  # a local, not a global: numba freezes globals read-only

    strobe = np.empty((max_periods + 1, 2))
    pstats = np.empty((max_periods + 1, NPS))
    # A transient period's record is read for its regimes only (the contact test's trigger, a
    # shadowing's contact structure, the tangent window's mask) unless the period ends up in the
    # steady window: RK4 keeps the regime record alone (about half a period's cost where it
    # impacts), except in the periods a window of a point that does not converge would take,
    # and completes the records of a window that needs them from its strobe states
    # (complete_records: the same period again, bit for bit).
    full_from = max(max_periods - int(settings[S_WINDOW]), 0) if method == METHOD_RK4 else 0
    full_row = np.zeros(max_periods + 1, dtype=np.bool_)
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
    # the drive-contact orbit at w as data, when the caller has it (a sweep computes it once for
    # both directions, numerics.branch_sweep.contact_orbits): the test from x needs no table then
    known = shortcut and contact.shape[0] == NCO and contact[CO_STATE] != CO_NONE
    if known and r0 == 1:
        dev = contact_fixed_point_of(contact, x, pstats[0], xv, Jp)
        if dev <= tol:
            rho_orbit = adopt_contact_fixed_point(Jp, xv, x, orbit, Jt)
            residual, order, status = dev, 1, STATUS_OK
            win_lo, win_hi = k, k + 1
            stats[ST_TRANSIENT] = k
    # (a taken orbit whose monodromy is not finite would need it integrated: never met, as its
    # closing test fails first, but then the grid is there)
    integrate = method == METHOD_RK4 and (status != STATUS_OK or n_record > 0 or not np.isfinite(rho_orbit))
    if integrate:
        if unit.shape[0] != 2 * n_steps + 1:
            unit = unit_table(prm, n_steps)
        table = frequency_table(w, unit)
    else:
        table = np.zeros((1, 6))
    # a regime's maps are built on first use (``built``), so they need no zero fill
    maps = np.empty((3, n_steps if integrate else 1, 6))
    built = np.zeros(3, dtype=np.int64)
    if shortcut and r0 != 0 and status != STATUS_OK and not (known and r0 == 1):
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
        newton_periods += seed_candidates(x, guess, seed_order, n_order, max_periods, prm, w, h, table, maps, built,
                                          shift, tol, cand, c_xs, c_end, c_J, c_ps, c_pts, c_res, c_rho, x_first)
    while k < max_periods and status != STATUS_OK:
        if method == METHOD_RK4:
            tangent = k >= tan_start
            full_row[k] = k >= full_from
            rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C,
                       pstats[k] if full_row[k] else pstats[k, PS_MASK:], empty, 0, Jt if tangent else nojac)
            if tangent:
                if tan_first < 0:
                    tan_first = k
                growth[k] = tangent_step(Jt, vt)
        else:
            dp5_period(x, prm, w, shift, hs, rtol, atol, hmax, DP_A, DP_B, DP_C, DP_E, DP_P, DP_CTRL,
                       pstats[k], empty, 0, 0)
            full_row[k] = True
        k += 1
        strobe[k, 0] = x[0]
        strobe[k, 1] = x[1]
        if not (np.isfinite(x[0]) and np.isfinite(x[1])) or abs(x[0]) > DIVERGENCE_BOUND:
            status = STATUS_DIVERGED
            break
        mask = int(pstats[k - 1, PS_MASK])
        if shortcut and k - last_try >= 16 and (mask == 1 or mask == 4):
            last_try = k
            if known and mask == 1:
                dev = contact_fixed_point_of(contact, x, pstats[k], xv, Jp)
            else:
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
                take, used = try_candidates(x, strobe, k, n_order, max_periods, prm, w, h, table, maps, built, shift,
                                            tol, cand, c_xs, c_end, c_J, c_ps, c_pts, c_res, c_rho, x_first)
                newton_periods += used
            if take == 0 and k < tan_start:
                # (not inside the tangent window: a declined shadowing there would cut the run
                # of tangent periods a point that never settles takes its exponent from)
                take = tracked_candidate(strobe, k, n_order, max_periods, tol, cand, c_xs, c_J, c_rho)
            if take > 0:
                m = take
                i = m - 1
                scale = 1.0 + max(abs(c_xs[i, 0]), abs(c_xs[i, 1]))
                k_before = k
                good, k = shadow_transient(x, c_xs[i], c_J[i], c_rho[i], c_ps[i], m, k, tol * scale, max_periods,
                                           prm, w, h, table, maps, built, shift, pstats, strobe)
                if good:
                    residual, rho_orbit = adopt_candidate(m, k, x, orbit, pstats, c_xs, c_end, c_ps, c_pts, c_res,
                                                          c_rho)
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
            order, residual = stroboscopic_order(strobe, k, 1.0 + max(abs(x[0]), abs(x[1])), tol, max_order,
                                                 residual)
            if order > 0:
                for j in range(order):
                    orbit[j, 0] = strobe[k - j, 0]
                    orbit[j, 1] = strobe[k - j, 1]
                win_lo = k - order
                win_hi = k
                complete_records(pstats, full_row, strobe, win_lo, win_hi, prm, w, h, table, maps, built, shift)
                status = STATUS_OK
                stats[ST_TRANSIENT] = k - order
                break
    if status == STATUS_NOT_CONVERGED:
        nwin = min(int(settings[S_WINDOW]), k)
        win_lo = k - nwin
        win_hi = k
        stats[ST_TRANSIENT] = k - nwin
        complete_records(pstats, full_row, strobe, win_lo, win_hi, prm, w, h, table, maps, built, shift)
    lam = np.nan
    lam_err = np.nan
    if n_lyap > 0 and status == STATUS_OK:
        if not np.isfinite(rho_orbit):
            # detected by the stroboscopic test: the monodromy over the orbit's m periods
            rho_orbit = monodromy_radius(x, order, prm, w, h, table, maps, built, shift, xv, Jt)
        lam = orbit_exponent(rho_orbit, order, period)
        lam_err = 0.0
    tan_mask = 0
    swell = np.nan  # growth rate of the state's own envelope over the tangent window
    if n_lyap > 0 and status == STATUS_NOT_CONVERGED and tan_first >= 0:
        lam, lam_err, swell, tan_mask = tangent_window_exponent(growth, strobe, pstats, tan_first + BURN, k, period)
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
        fill_unsettled_samples(samples, strobe, k, status == STATUS_NOT_CONVERGED)
    if status == STATUS_DIVERGED:
        stats[ST_IMPACT] = 0
        stats[ST_TRANSIENT] = k
        return stats, x, np.zeros((0, 3)), unit
    (stats[ST_FD_STD], stats[ST_FD_MEAN], stats[ST_FD_MIN], stats[ST_FD_MAX], stats[ST_P_MIN],
     stats[ST_P_MAX], mask, stats[ST_SWITCHES], stats[ST_LFD_MEAN]) = window_statistics(
        pstats, win_lo, win_hi, period, shift)
    stats[ST_IMPACT] = impact_from_mask(mask)

    if n_record <= 0:
        return stats, x, np.zeros((0, 3)), unit
    return stats, x, record_periods(x, n_record, n_steps, method, prm, w, h, table, maps, built, shift, hs, rtol,
                                    atol, hmax), unit
