"""The adaptive Dormand-Prince 5(4) period: one mesh period with PI step-size control, dense
output, and contact switches (grazing excursions included) located on the continuous extension.

The reference-grade method (``SolverSettings(method="dopri5")``): like
:func:`hypoid.numerics.rk4.rk4_period` it integrates one mesh period from local time 0 and fills
the per-period record (:mod:`hypoid.numerics.period_stats`) the steady-state driver combines.
Everything is module level with ``cache=True, nogil=True``.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import COEF_K, NCOEF, NSTATE, coefficient_row, harmonic_phasors, mesh_force, regime_of
from hypoid.numerics.period_stats import (PS_EVENTS, PS_IFD, PS_IFD2, PS_ILFD, PS_PMAX, PS_PMIN, observe,
                                          reset_period_stats)
from hypoid.numerics.regimes import leaves, regime_after, switch_boundary
from hypoid.numerics.runge_kutta import (
    CTRL_MIN,
    accepted_factor,
    controller,
    rejected_factor,
    rk_combine,
    rk_stages_from,
    stage_workspace,
)
from hypoid.numerics.tableau import DOPRI5


# dp5_period reuses the last stage as the next first one (FSAL): only valid for such a tableau.
if not DOPRI5.fsal:
    raise RuntimeError("dp5_period needs an FSAL tableau")
#: Its step-size controller, from the tableau's error order.
DP_CTRL = controller(DOPRI5.error_order)


@njit(cache=True, nogil=True)
def dense_eval(y, h, K, P, theta, out):
    """Dormand-Prince continuous extension at ``theta`` in [0, 1] of the last step."""
    for j in range(NSTATE):
        acc = 0.0
        for i in range(P.shape[0]):
            q = 0.0
            th = theta
            for c in range(P.shape[1]):
                q += P[i, c] * th
                th *= theta
            acc += K[i, j] * q
        out[j] = y[j] + h * acc


@njit(cache=True, nogil=True)
def dense_p_extrema(p0, h, K, P, th_end, coef):
    """``(lo, th_lo, hi, th_hi)``: min and max of p over theta in [0, ``th_end``] on the
    Dormand-Prince continuous extension of the last step, and where they are.

    The extension is a polynomial in theta, ``p(th) = p0 + sum_c coef[c] th^(c+1)`` with
    ``coef[c] = h sum_i K[i, 0] P[i, c]`` (``coef``: scratch of ``P.shape[1]``).  Interior extrema
    are the roots of p'(th), bracketed on 16 sub-intervals and bisected to ~1e-10 in theta (the
    value is then exact to the extension's own accuracy, O(h^5): the quarter points of a step,
    read alone, miss an extremum by up to ~A (w h / 8)^2).  ``th_lo`` / ``th_hi`` are 0 or
    ``th_end`` when the extremum sits at an end of the interval.
    """
    nc = P.shape[1]
    for c in range(nc):
        acc = 0.0
        for i in range(P.shape[0]):
            acc += K[i, 0] * P[i, c]
        coef[c] = h * acc
    p_end = p0
    th = th_end
    for c in range(nc):
        p_end += coef[c] * th
        th *= th_end
    lo, tlo, hi, thi = p0, 0.0, p0, 0.0
    if p_end < lo:
        lo, tlo = p_end, th_end
    if p_end > hi:
        hi, thi = p_end, th_end
    n_sub = 16
    d_prev = coef[0]  # p'(0)
    for k in range(1, n_sub + 1):
        b = th_end * k / n_sub
        d_b = 0.0
        pw = 1.0
        for c in range(nc):
            d_b += (c + 1) * coef[c] * pw
            pw *= b
        if d_prev == 0.0 or d_prev * d_b < 0.0:
            a = th_end * (k - 1) / n_sub
            lo_t, hi_t = a, b
            s_a = d_prev
            if d_prev != 0.0:
                for _ in range(34):
                    mid = 0.5 * (lo_t + hi_t)
                    d_m = 0.0
                    pw = 1.0
                    for c in range(nc):
                        d_m += (c + 1) * coef[c] * pw
                        pw *= mid
                    if d_m * s_a > 0.0:
                        lo_t = mid
                    else:
                        hi_t = mid
            t_r = 0.5 * (lo_t + hi_t) if d_prev != 0.0 else a
            if 0.0 < t_r < th_end:
                val = p0
                pw = t_r
                for c in range(nc):
                    val += coef[c] * pw
                    pw *= t_r
                if val < lo:
                    lo, tlo = val, t_r
                if val > hi:
                    hi, thi = val, t_r
        d_prev = d_b
    return lo, tlo, hi, thi


@njit(cache=True, nogil=True)
def dense_crossing(y, h, K, P, lo, hi, b, sign, yd):
    """Bisection on the continuous extension for p = ``b`` in theta in [``lo``, ``hi``]: ``sign``
    is the side of b the state is on at ``lo`` (+1: p > b).  Returns the first theta past b."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dense_eval(y, h, K, P, mid, yd)
        if (yd[0] - b) * sign > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


#: A step's interior extremum must pass a contact boundary by this much (half-backlash units) to
#: count as a grazing excursion: a state restarted on the boundary does not re-trigger on rounding.
GRAZE_MARGIN = 1e-12


@njit(cache=True, nogil=True)
def dp5_period(x, prm, w, shift, hs, rtol, atol, hmax, A, B, C, E, P, ctrl, ps, rec, rec_off, n_rec):
    """Integrate one mesh period with adaptive Dormand-Prince 5(4); returns the end regime.

    PI step-size control on (p, v); the mesh-force integrals ride along as extra states, so the
    averages are 5th-order accurate. After each accepted step the dense output is scanned for a
    contact switch -- at its quarter points and at its interior extrema (:func:`dense_p_extrema`),
    so a grazing excursion shorter than a quarter step is seen -- which is located by bisection
    on the continuous extension; integration restarts there in the new regime.  p_min / p_max
    are the extension's in-step extrema. ``hs = (h, previous error)`` carries the controller state
    between periods; ``ctrl`` holds the controller's constants
    (:func:`~hypoid.numerics.runge_kutta.controller`, from the tableau's error order), which only
    :func:`~hypoid.numerics.runge_kutta.accepted_factor` and
    :func:`~hypoid.numerics.runge_kutta.rejected_factor` read.

    FSAL: the last stage of an accepted step is ``f`` at its end point, so it is the next step's
    first stage (Dormand-Prince's B row equals its last A row); it is re-evaluated only where
    the state is reset (start of the period, located contact switch: the regime changes).
    """
    period = 2.0 * np.pi / w
    record = rec.shape[0] > 0
    reset_period_stats(ps)
    s = C.shape[0]
    stage_cf, K, ytmp, y = stage_workspace(s)
    phasors = harmonic_phasors(prm)  # every stage evaluates the coefficients
    ynew = np.zeros(NSTATE)
    yd = np.zeros(NSTATE)
    cf = np.empty(NCOEF)
    coef = np.empty(P.shape[1])
    y[0] = x[0]
    y[1] = x[1]
    r = regime_of(y[0])
    coefficient_row(0.0, w, prm, phasors, cf)
    observe(ps, y[0], mesh_force(y[0], y[1], r, cf[COEF_K], prm), r)
    t = 0.0
    h = hs[0] if hs[0] > 0.0 else 0.05 * hmax
    err_prev = hs[1] if hs[1] > 0.0 else 1e-4
    next_out = 0
    if record:
        rec[rec_off, 0] = y[0]
        rec[rec_off, 1] = y[1]
        rec[rec_off, 2] = mesh_force(y[0], y[1], r, cf[COEF_K], prm)
        next_out = 1
    t_end_tol = 1e-12 * period
    fsal = False  # K[0] holds f(t, y) (from the last accepted step, or a rejected attempt)
    while t < period - t_end_tol:
        h = min(h, hmax)
        last = t + h >= period - t_end_tol
        if last:
            h = period - t
        first = 1 if fsal else 0
        for i in range(first, s):
            coefficient_row(t + C[i] * h, w, prm, phasors, stage_cf[i])
        rk_stages_from(y, h, r, prm, shift, A, stage_cf, K, ytmp, first)
        rk_combine(y, h, B, K, ynew)
        fsal = True  # whatever happens to this attempt, K[0] = f(t, y) stays valid
        err = 0.0
        for j in range(2):
            e = 0.0
            for i in range(s):
                e += E[i] * K[i, j]
            sc = atol + rtol * max(abs(y[j]), abs(ynew[j]))
            err += (h * e / sc) ** 2
        err = np.sqrt(0.5 * err)
        if not np.isfinite(err):
            h *= ctrl[CTRL_MIN]
            if h < 1e-14 * period:
                x[0] = np.nan
                x[1] = np.nan
                return r
            continue
        if err > 1.0:
            h *= rejected_factor(ctrl, err)
            continue
        # accepted: look for a contact switch at four points of the continuous extension
        theta_hit = -1.0
        b = 0.0
        for q in range(1, 5):
            th = q / 4.0
            if q < 4:
                dense_eval(y, h, K, P, th, yd)
                pq = yd[0]
            else:
                pq = ynew[0]
            if leaves(r, pq):
                b = switch_boundary(r, pq)
                sign = 1.0 if (y[0] - b) > 0.0 or (y[0] == b and y[1] > 0.0) else -1.0
                theta_hit = dense_crossing(y, h, K, P, (q - 1) / 4.0, th, b, sign, yd)
                break
        if theta_hit < 0.0:
            # a grazing excursion between the quarter points: the extension's interior extremum
            # leaves the regime and comes back within the step.  Locate it like any switch (the
            # sweeps then see the contact loss / the back-side touch, and integrate through it)
            lo, tlo, hi, thi = dense_p_extrema(y[0], h, K, P, 1.0, coef)
            th_out = -1.0
            if r == 1 and lo < 1.0 - GRAZE_MARGIN and 0.0 < tlo < 1.0:
                th_out, b = tlo, 1.0
            elif r == -1 and hi > -1.0 + GRAZE_MARGIN and 0.0 < thi < 1.0:
                th_out, b = thi, -1.0
            elif r == 0:
                if hi > 1.0 + GRAZE_MARGIN and 0.0 < thi < 1.0:
                    th_out, b = thi, 1.0
                if lo < -1.0 - GRAZE_MARGIN and 0.0 < tlo < 1.0 and (th_out < 0.0 or tlo < th_out):
                    th_out, b = tlo, -1.0
            if th_out > 0.0:
                sign = 1.0 if (y[0] - b) > 0.0 or (y[0] == b and y[1] > 0.0) else -1.0
                theta_hit = dense_crossing(y, h, K, P, 0.0, th_out, b, sign, yd)
        t_stop = t + (theta_hit * h if theta_hit > 0.0 else h)
        # outputs and extremes over (t, t_stop] in regime r
        if record:
            while next_out < n_rec and next_out * period / n_rec <= t_stop + 1e-15:
                th = (next_out * period / n_rec - t) / h
                dense_eval(y, h, K, P, th, yd)
                coefficient_row(next_out * period / n_rec, w, prm, phasors, cf)
                rec[rec_off + next_out, 0] = yd[0]
                rec[rec_off + next_out, 1] = yd[1]
                rec[rec_off + next_out, 2] = mesh_force(yd[0], yd[1], r, cf[COEF_K], prm)
                next_out += 1
        frac = theta_hit if theta_hit > 0.0 else 1.0
        for q in range(1, 4):
            th = frac * q / 4.0
            dense_eval(y, h, K, P, th, yd)
            coefficient_row(t + th * h, w, prm, phasors, cf)
            observe(ps, yd[0], mesh_force(yd[0], yd[1], r, cf[COEF_K], prm), r)
        # p_min / p_max: the in-step extrema of the extension over (t, t_stop], not only its
        # sample points (cf. observe_step for RK4)
        lo, _, hi, _ = dense_p_extrema(y[0], h, K, P, frac, coef)
        if lo < ps[PS_PMIN]:
            ps[PS_PMIN] = lo
        if hi > ps[PS_PMAX]:
            ps[PS_PMAX] = hi
        if theta_hit > 0.0:
            dense_eval(y, h, K, P, theta_hit, yd)
            yd[0] = b
            coefficient_row(t_stop, w, prm, phasors, cf)
            observe(ps, b, mesh_force(b, yd[1], r, cf[COEF_K], prm), r)
            r = regime_after(r, b)
            observe(ps, b, mesh_force(b, yd[1], r, cf[COEF_K], prm), r)
            ps[PS_EVENTS] += 1.0
            for j in range(NSTATE):
                y[j] = yd[j]
            t = t_stop
            fsal = False  # new state and regime: the first stage must be evaluated
            # restart: keep the step size that was just accepted, at most
            continue
        for j in range(NSTATE):
            y[j] = ynew[j]
            K[0, j] = K[s - 1, j]  # FSAL
        t = period if last else t + h
        coefficient_row(t, w, prm, phasors, cf)
        observe(ps, y[0], mesh_force(y[0], y[1], r, cf[COEF_K], prm), r)
        factor = accepted_factor(ctrl, err, err_prev)
        err_prev = max(err, 1e-4)
        if not last:
            h *= factor
        else:
            hs[0] = h * factor
    ps[PS_IFD] = y[2]
    ps[PS_IFD2] = y[3]
    ps[PS_ILFD] = y[4]
    hs[1] = err_prev
    x[0] = y[0]
    x[1] = y[1]
    return r
