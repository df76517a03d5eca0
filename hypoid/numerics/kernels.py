"""Numba kernels: one generic Runge-Kutta stage routine, the fixed-step RK4 period integrator
(tabulated coefficients, per-regime affine step maps, located contact switches) and the adaptive
Dormand-Prince 5(4) period integrator (PI control, dense output, event location).

Both integrate one mesh period at a time from local time 0 (the coefficients are T-periodic, so
period k starts at the same phase as period 0) and return the per-period integrals the steady
state driver (:mod:`hypoid.numerics.steady`) combines.  Everything is module level with
``cache=True, nogil=True`` so threads run branches in parallel and warm processes start at once.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import (
    COEF_C,
    COEF_DK,
    COEF_DL,
    COEF_F,
    COEF_K,
    COEF_L,
    NCOEF,
    NSTATE,
    acceleration,
    coefficient_row,
    coefficient_table,
    coefficients,
    derivatives,
    grid_phases,
    mesh_force,
    mesh_force_rate,
    regime_of,
)
from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP

# Per-period record: integrals over the period, extremes, visited-regime mask, switch count.
PS_IFD, PS_IFD2, PS_ILFD, PS_FDMIN, PS_FDMAX, PS_PMIN, PS_PMAX, PS_MASK, PS_EVENTS = range(9)
NPS = 9

#: Empty record / Jacobian arguments of :func:`rk4_period` for Python callers (0 rows switch
#: them off; jitted callers make their own: numba freezes globals read-only).
NO_RECORD = np.zeros((0, 3))
NO_JACOBIAN = np.zeros((0, 2))

#: Switches allowed inside one step before the step is accepted as is (grazing chatter guard).
MAX_SWITCHES_PER_STEP = 8
#: Step-size controller constants (Hairer, Norsett & Wanner; Gustafsson's PI control).  The
#: exponents depend on the embedded error estimate's order q: see :func:`controller`.
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
(CTRL_SAFETY, CTRL_MIN, CTRL_MAX, CTRL_ALPHA, CTRL_BETA, CTRL_REJECT) = range(6)


def controller(error_order: int) -> np.ndarray:
    """PI controller constants for an embedded pair whose error estimate is of order ``q``:
    ``(safety, min factor, max factor, alpha, beta, rejection exponent)`` with the classical
    ``alpha = 0.7 / (q + 1)``, ``beta = 0.4 / (q + 1)`` and ``-1 / (q + 1)`` after a rejection
    (the local error of the estimate scales like ``h^(q + 1)``)."""
    if error_order < 1:
        raise ValueError("a step-size controller needs an embedded error estimate (error_order >= 1)")
    q1 = float(error_order + 1)
    return np.array([SAFETY, MIN_FACTOR, MAX_FACTOR, 0.7 / q1, 0.4 / q1, -1.0 / q1])


@njit(cache=True, nogil=True)
def accepted_factor(ctrl, err, err_prev):
    """Step-size factor after an accepted step (PI control on this and the previous error)."""
    if err <= 0.0:
        return ctrl[CTRL_MAX]
    factor = ctrl[CTRL_SAFETY] * err ** (-ctrl[CTRL_ALPHA]) * err_prev ** ctrl[CTRL_BETA]
    return min(ctrl[CTRL_MAX], max(ctrl[CTRL_MIN], factor))


@njit(cache=True, nogil=True)
def rejected_factor(ctrl, err):
    """Step-size factor after a rejected step (``err > 1``; no PI memory there)."""
    return max(ctrl[CTRL_MIN], ctrl[CTRL_SAFETY] * err ** ctrl[CTRL_REJECT])


@njit(cache=True, nogil=True)
def regime_bit(r):
    if r > 0:
        return BIT_DRIVE
    if r < 0:
        return BIT_BACK
    return BIT_GAP


@njit(cache=True, nogil=True)
def leaves(r, p):
    """True when ``p`` lies outside regime ``r`` (a contact switch happened)."""
    if r == 1:
        return p < 1.0
    if r == -1:
        return p > -1.0
    return p >= 1.0 or p <= -1.0


@njit(cache=True, nogil=True)
def switch_boundary(r, p_out):
    """The boundary p = +-1 crossed when leaving regime ``r`` towards ``p_out``."""
    if r != 0:
        return float(r)
    return 1.0 if p_out >= 1.0 else -1.0


@njit(cache=True, nogil=True)
def regime_after(r, b):
    """Regime entered when crossing boundary ``b`` from regime ``r``."""
    if r != 0:
        return 0
    return 1 if b > 0 else -1


@njit(cache=True, nogil=True)
def stage_workspace(n_stages):
    """Scratch arrays of :func:`rk_stages`: stage coefficients, stages, a stage state, a state."""
    return np.empty((n_stages, NCOEF)), np.empty((n_stages, NSTATE)), np.empty(NSTATE), np.zeros(NSTATE)


@njit(cache=True, nogil=True)
def rk_stages(y, h, r, prm, shift, A, stage_cf, K, ytmp):
    """The generic explicit Runge-Kutta stages: ``K[i] = f(y + h sum_j A[i, j] K[j])``.

    ``stage_cf[i]`` holds the coefficient row at the stage time (from a table or evaluated
    directly); the regime ``r`` is fixed over the step.
    """
    rk_stages_from(y, h, r, prm, shift, A, stage_cf, K, ytmp, 0)


@njit(cache=True, nogil=True)
def rk_stages_from(y, h, r, prm, shift, A, stage_cf, K, ytmp, first):
    """:func:`rk_stages` from stage ``first`` on, ``K[:first]`` given (FSAL: ``first = 1``)."""
    s = A.shape[0]
    for i in range(first, s):
        for j in range(NSTATE):
            ytmp[j] = y[j]
        for m in range(i):
            a = A[i, m]
            if a != 0.0:
                for j in range(NSTATE):
                    ytmp[j] += h * a * K[m, j]
        derivatives(stage_cf[i], ytmp, r, prm, shift, K[i])


@njit(cache=True, nogil=True)
def rk_combine(y, h, B, K, out):
    for j in range(NSTATE):
        acc = 0.0
        for i in range(B.shape[0]):
            acc += B[i] * K[i, j]
        out[j] = y[j] + h * acc


@njit(cache=True, nogil=True)
def direct_step(t, y, h, r, w, prm, shift, A, B, C, stage_cf, K, ytmp, out):
    """One step with the coefficients evaluated at the stage times ``t + C h`` (once per
    distinct time: RK4's two midpoint stages share theirs)."""
    for i in range(C.shape[0]):
        if i > 0 and C[i] == C[i - 1]:
            stage_cf[i, :] = stage_cf[i - 1, :]
        else:
            coefficient_row(t + C[i] * h, w, prm, stage_cf[i])
    rk_stages(y, h, r, prm, shift, A, stage_cf, K, ytmp)
    rk_combine(y, h, B, K, out)


#: Imaginary step of the complex-step derivative; any tiny value works (no subtraction occurs).
CSTEP = 1e-30


@njit(cache=True, nogil=True)
def rk_step_complex(t0, s, p, v, r, w, prm, A, B, C, cf, kp, kv):
    """One explicit RK step of length ``s`` from time ``t0`` on the state ``(p, v)`` in regime ``r``.

    Generic in the number type: called with complex arguments it yields complex-step
    derivatives.  Same tableau and stage order as the engine's ``direct_step``, and like it
    evaluates the coefficients once per distinct stage time.  ``cf`` (``(s, 2)``), ``kp``,
    ``kv`` (``(s,)``) are complex scratch arrays (:func:`step_derivatives` allocates them once).
    """
    ns = C.shape[0]
    for i in range(ns):
        if i > 0 and C[i] == C[i - 1]:
            cf[i, 0] = cf[i - 1, 0]
            cf[i, 1] = cf[i - 1, 1]
        else:
            c, F, k, dk, L, dL = coefficients(t0 + C[i] * s + 0j, w, prm)
            cf[i, 0] = c
            cf[i, 1] = F
    return rk_step_on(cf, s, p, v, r, prm, A, B, kp, kv)


@njit(cache=True, nogil=True)
def rk_step_on(cf, s, p, v, r, prm, A, B, kp, kv):
    """:func:`rk_step_complex` with the stage coefficients ``cf[i] = (c, F)`` given; ``kp``,
    ``kv`` receive the stages (stage i reads only the earlier ones)."""
    ns = B.shape[0]
    for i in range(ns):
        yp = p + 0j
        yv = v + 0j
        for m in range(i):
            a = A[i, m]
            if a != 0.0:
                yp += s * a * kp[m]
                yv += s * a * kv[m]
        kp[i] = yv
        kv[i] = acceleration(yp, yv, r, cf[i, 0], cf[i, 1], prm)
    ap = 0j
    av = 0j
    for i in range(ns):
        ap += B[i] * kp[i]
        av += B[i] * kv[i]
    return p + s * ap, v + s * av


@njit(cache=True, nogil=True)
def step_derivatives(t0, s, p, v, r, w, prm, A, B, C, out):
    """Derivatives of one RK step's end state: ``out[:, 0:2]`` d/d(p, v), ``out[:, 2]`` d/dt0,
    ``out[:, 3]`` d/ds (rows: p, v), by complex steps of size :data:`CSTEP`.

    The state derivatives leave the stage times real, so their two steps share one set of
    real stage coefficients; only the time derivatives evaluate coefficients at complex times
    (once per distinct stage time, as everywhere).
    """
    e = CSTEP * 1j
    ns = C.shape[0]
    cf = np.empty((ns, 2), dtype=np.complex128)
    for i in range(ns):
        if i > 0 and C[i] == C[i - 1]:
            cf[i, 0] = cf[i - 1, 0]
            cf[i, 1] = cf[i - 1, 1]
        else:
            c, F, k, dk, L, dL = coefficients(t0 + C[i] * s, w, prm)
            cf[i, 0] = c
            cf[i, 1] = F
    cfc = np.empty((ns, 2), dtype=np.complex128)
    kp = np.empty(ns, dtype=np.complex128)
    kv = np.empty(ns, dtype=np.complex128)
    for q in range(4):
        if q < 2:
            p1, v1 = rk_step_on(cf, s + 0j, p + (e if q == 0 else 0j), v + (e if q == 1 else 0j), r, prm, A, B,
                                kp, kv)
        else:
            p1, v1 = rk_step_complex(t0 + (e if q == 2 else 0j), s + (e if q == 3 else 0j), p + 0j, v + 0j,
                                     r, w, prm, A, B, C, cfc, kp, kv)
        out[0, q] = p1.imag / CSTEP
        out[1, q] = v1.imag / CSTEP


# ----------------------------------------------------------------------------------------
# Fixed-step RK4 on a tabulated period
# ----------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def tabulate(w, prm, n_steps):
    """Coefficient rows at the 2N+1 step and half-step times of one mesh period."""
    table = np.empty((2 * n_steps + 1, NCOEF))
    coefficient_table(w, prm, grid_phases(n_steps), table)
    return table


@njit(cache=True, nogil=True)
def linear_fields(table, r, prm, out):
    """``f(t_j, y) = A_j y + b_j`` for ``(p, v)`` at every table row in regime ``r``:
    ``out[j] = (A00, A01, A10, A11, b0, b1)``.

    Within one regime the equation is linear in ``(p, v)``: ``p' = v`` and ``v' =``
    :func:`~hypoid.numerics.equation.acceleration`, whose matrix row and offset are read off at
    the origin and the two unit vectors (exact: it is affine there), so the equation is still
    written in one place.  The table is indexed, not sliced per row (a slice in a loop costs a
    reference count pair, more than the arithmetic here).
    """
    for j in range(out.shape[0]):
        c = table[j, COEF_C]
        F = table[j, COEF_F]
        a0 = acceleration(0.0, 0.0, r, c, F, prm)
        out[j, 0] = 0.0
        out[j, 1] = 1.0
        out[j, 2] = acceleration(1.0, 0.0, r, c, F, prm) - a0
        out[j, 3] = acceleration(0.0, 1.0, r, c, F, prm) - a0
        out[j, 4] = 0.0
        out[j, 5] = a0


@njit(cache=True, nogil=True)
def build_affine_maps(table, h, r, prm, A, B, C, maps):
    """Affine maps ``x_{n+1} = M_n x_n + d_n`` of one RK4 step in regime ``r``.

    Within one regime the equation is linear in ``(p, v)``, ``f = A(t) y + b(t)``
    (:func:`linear_fields`), so the generic RK step is affine and its map follows from the
    stages carried as affine functions of the start state: ``K_i = A(t_i) Y_i + b(t_i)`` with
    ``Y_i = y + h sum_j A[i, j] K_j``, all 2x2 matrix algebra (``maps[n] = (M00, M01, M10, M11,
    d0, d1)``); stepping is then a 2x2 multiply-add, with no coefficient evaluation.  All
    arrays are indexed element-wise (no row slices in the loop: see :func:`linear_fields`).
    """
    s = C.shape[0]
    lin = np.empty((table.shape[0], 6))
    linear_fields(table, r, prm, lin)
    row = np.empty(s, dtype=np.int64)  # stage i reads table row 2 n + row[i] (t_n + C[i] h)
    for i in range(s):
        row[i] = int(round(2.0 * C[i]))
    # stage i as an affine function of y: K_i = [[K[i,0], K[i,1]], [K[i,2], K[i,3]]] y + K[i,4:6];
    # Y_i = y + h sum_m A[i, m] K_m likewise (matrix part y00..y11, offset yd0, yd1)
    K = np.empty((s, 6))
    for n in range(maps.shape[0]):
        for i in range(s):
            y00, y01, y10, y11, yd0, yd1 = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
            for m in range(i):
                if A[i, m] != 0.0:
                    c = h * A[i, m]
                    y00 += c * K[m, 0]
                    y01 += c * K[m, 1]
                    y10 += c * K[m, 2]
                    y11 += c * K[m, 3]
                    yd0 += c * K[m, 4]
                    yd1 += c * K[m, 5]
            q = 2 * n + row[i]
            f0 = lin[q, 0]
            f1 = lin[q, 1]
            f2 = lin[q, 2]
            f3 = lin[q, 3]
            K[i, 0] = f0 * y00 + f1 * y10
            K[i, 1] = f0 * y01 + f1 * y11
            K[i, 2] = f2 * y00 + f3 * y10
            K[i, 3] = f2 * y01 + f3 * y11
            K[i, 4] = f0 * yd0 + f1 * yd1 + lin[q, 4]
            K[i, 5] = f2 * yd0 + f3 * yd1 + lin[q, 5]
        m00, m01, m10, m11, d0, d1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for i in range(s):
            b = B[i]
            m00 += b * K[i, 0]
            m01 += b * K[i, 1]
            m10 += b * K[i, 2]
            m11 += b * K[i, 3]
            d0 += b * K[i, 4]
            d1 += b * K[i, 5]
        maps[n, 0] = 1.0 + h * m00
        maps[n, 1] = h * m01
        maps[n, 2] = h * m10
        maps[n, 3] = 1.0 + h * m11
        maps[n, 4] = h * d0
        maps[n, 5] = h * d1


@njit(cache=True, nogil=True)
def point_values(p, v, r, table, j, prm):
    """Fd, dFd/dt, L and dL/dt at one state, coefficients from row ``j`` of ``table``: the
    endpoint data of the quadrature."""
    k = table[j, COEF_K]
    a = acceleration(p, v, r, table[j, COEF_C], table[j, COEF_F], prm)
    fd = mesh_force(p, v, r, k, prm)
    dfd = mesh_force_rate(p, v, a, r, k, table[j, COEF_DK], prm)
    return fd, dfd, table[j, COEF_L], table[j, COEF_DL]


@njit(cache=True, nogil=True)
def quad_terms(s, fd0, dfd0, l0, dl0, fd1, dfd1, l1, dl1, shift):
    """The integrals of Fd, (Fd - shift)^2 and L Fd over a sub-interval of length ``s`` inside
    one regime.

    Corrected trapezoid rule (Euler-Maclaurin with exact end derivatives): exact for cubics,
    4th order like RK4, and never straddles a contact switch, where Fd jumps.
    """
    c = s * s / 12.0
    ifd = 0.5 * s * (fd0 + fd1) + c * (dfd0 - dfd1)
    g0 = fd0 - shift
    g1 = fd1 - shift
    ifd2 = 0.5 * s * (g0 * g0 + g1 * g1) + c * (2.0 * g0 * dfd0 - 2.0 * g1 * dfd1)
    ilfd = 0.5 * s * (l0 * fd0 + l1 * fd1) + c * (dl0 * fd0 + l0 * dfd0 - dl1 * fd1 - l1 * dfd1)
    return ifd, ifd2, ilfd


@njit(cache=True, nogil=True)
def reset_period_stats(ps):
    ps[PS_IFD] = 0.0
    ps[PS_IFD2] = 0.0
    ps[PS_ILFD] = 0.0
    ps[PS_FDMIN] = np.inf
    ps[PS_FDMAX] = -np.inf
    ps[PS_PMIN] = np.inf
    ps[PS_PMAX] = -np.inf
    ps[PS_MASK] = 0.0
    ps[PS_EVENTS] = 0.0


@njit(cache=True, nogil=True)
def observe_values(fdmin, fdmax, pmin, pmax, mask, p, fd, r):
    """The running extrema and regime mask after one observed state."""
    if fd < fdmin:
        fdmin = fd
    if fd > fdmax:
        fdmax = fd
    if p < pmin:
        pmin = p
    if p > pmax:
        pmax = p
    return fdmin, fdmax, pmin, pmax, mask | regime_bit(r)


@njit(cache=True, nogil=True)
def observe(ps, p, fd, r):
    (ps[PS_FDMIN], ps[PS_FDMAX], ps[PS_PMIN], ps[PS_PMAX], mask) = observe_values(
        ps[PS_FDMIN], ps[PS_FDMAX], ps[PS_PMIN], ps[PS_PMAX], int(ps[PS_MASK]), p, fd, r)
    ps[PS_MASK] = float(mask)


@njit(cache=True, nogil=True)
def hermite_extrema(p0, d0, p1, d1):
    """``(p_lo, th_lo, p_hi, th_hi)``: min and max over theta in [0, 1] of the cubic Hermite
    interpolant with end values ``p0``, ``p1`` and end slopes ``d0``, ``d1`` (scaled by the step).

    H(th) = p0 + d0 th + c2 th^2 + c3 th^3; interior extrema are the roots of H' (a quadratic).
    The interpolant reproduces the step's solution to O(h^4), so its extremum is the in-step
    extremum (read off the grid, p_min / p_max are off by ~A (w h)^2 / 8).
    """
    c2 = 3.0 * (p1 - p0) - 2.0 * d0 - d1
    c3 = 2.0 * (p0 - p1) + d0 + d1
    lo, tlo, hi, thi = p0, 0.0, p0, 0.0
    if p1 < lo:
        lo, tlo = p1, 1.0
    if p1 > hi:
        hi, thi = p1, 1.0
    # H'(th) = d0 + 2 c2 th + 3 c3 th^2
    qa = 3.0 * c3
    qb = 2.0 * c2
    qc = d0
    r0 = -1.0
    r1 = -1.0
    if abs(qa) <= 1e-14 * (abs(qb) + abs(qc)):
        if qb != 0.0:
            r0 = -qc / qb
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = np.sqrt(disc)
            q = -0.5 * (qb + (sq if qb >= 0.0 else -sq))  # the numerically stable pair
            if q != 0.0:
                r0 = q / qa
                r1 = qc / q
            else:
                r0 = 0.0
    for th in (r0, r1):
        if 0.0 < th < 1.0:
            val = p0 + th * (d0 + th * (c2 + th * c3))
            if val < lo:
                lo, tlo = val, th
            if val > hi:
                hi, thi = val, th
    return lo, tlo, hi, thi


#: Largest |weight| of an end slope in the cubic Hermite basis: max of theta (1 - theta)^2 on [0, 1].
HERMITE_SLOPE_WEIGHT = 4.0 / 27.0


@njit(cache=True, nogil=True)
def observe_step_values(pmin, pmax, m, p0, v0, p1, v1, s, r):
    """Fold the in-step extrema of p over a (sub-)step of length ``s`` in regime ``r`` into the
    period record: p_min / p_max from the Hermite interpolant, and the regime bit of a grazing
    excursion that leaves the regime and comes back inside the step (the step's ends, all the
    kernel checks, stay in ``r``).  Observation only: the step itself is unchanged.

    Most steps cannot change the record: the interpolant lies within ``(4/27)(|d0| + |d1|)`` of
    its end values' range (the Hermite slope weights peak at 4/27), so when that envelope, widened
    by a rounding margin far above the cubic's evaluation error, stays inside the running p range
    and on the step's side of every contact boundary not yet flagged, the extrema are not solved
    for (the record is then exactly what solving would have left).

    Returns the updated ``(p_min, p_max, mask)``.
    """
    d0 = v0 * s
    d1 = v1 * s
    spread = HERMITE_SLOPE_WEIGHT * (abs(d0) + abs(d1)) + 1e-13 * (abs(p0) + abs(p1) + abs(d0) + abs(d1))
    lb = min(p0, p1) - spread
    ub = max(p0, p1) + spread
    if lb >= pmin and ub <= pmax:
        if r > 0:
            quiet = lb >= 1.0 or (m & BIT_GAP) != 0
        elif r < 0:
            quiet = ub <= -1.0 or (m & BIT_GAP) != 0
        else:
            quiet = (ub < 1.0 or (m & BIT_DRIVE) != 0) and (lb > -1.0 or (m & BIT_BACK) != 0)
        if quiet:
            return pmin, pmax, m
    lo, _, hi, _ = hermite_extrema(p0, d0, p1, d1)
    if lo < pmin:
        pmin = lo
    if hi > pmax:
        pmax = hi
    if r > 0 and lo < 1.0:
        m |= BIT_GAP
    elif r < 0 and hi > -1.0:
        m |= BIT_GAP
    elif r == 0:
        if hi >= 1.0:
            m |= BIT_DRIVE
        if lo <= -1.0:
            m |= BIT_BACK
    return pmin, pmax, m


@njit(cache=True, nogil=True)
def observe_step(ps, p0, v0, p1, v1, s, r):
    """:func:`observe_step_values` on a period record."""
    ps[PS_PMIN], ps[PS_PMAX], m = observe_step_values(ps[PS_PMIN], ps[PS_PMAX], int(ps[PS_MASK]), p0, v0, p1, v1,
                                                      s, r)
    ps[PS_MASK] = float(m)


@njit(cache=True, nogil=True)
def window_statistics(pstats, lo, hi, period, shift):
    """Combine per-period records ``pstats[lo:hi]`` into steady-window statistics.

    Returns ``(fd_std, fd_mean, fd_min, fd_max, p_min, p_max, mask, switches_per_period,
    lfd_mean)``: time averages over the whole periods of the window (the integrals are exact per
    regime segment, so the STD converges at the integrator's order).
    """
    ifd = 0.0
    ifd2 = 0.0
    ilfd = 0.0
    fdmin = np.inf
    fdmax = -np.inf
    pmin = np.inf
    pmax = -np.inf
    mask = 0
    events = 0.0
    for j in range(lo, hi):
        ifd += pstats[j, PS_IFD]
        ifd2 += pstats[j, PS_IFD2]
        ilfd += pstats[j, PS_ILFD]
        fdmin = min(fdmin, pstats[j, PS_FDMIN])
        fdmax = max(fdmax, pstats[j, PS_FDMAX])
        pmin = min(pmin, pstats[j, PS_PMIN])
        pmax = max(pmax, pstats[j, PS_PMAX])
        mask |= int(pstats[j, PS_MASK])
        events += pstats[j, PS_EVENTS]
    nwin = hi - lo
    tw = nwin * period
    mean = ifd / tw
    std = np.sqrt(max(ifd2 / tw - (mean - shift) ** 2, 0.0))
    return std, mean, fdmin, fdmax, pmin, pmax, mask, events / nwin, ilfd / tw


@njit(cache=True, nogil=True)
def hermite_root(p0, d0, p1, d1, b):
    """First crossing of ``b`` in (0, 1] by the cubic Hermite interpolant of a step.

    ``d0``, ``d1`` are the end slopes scaled by the step length.  The start is taken to be
    inside the regime (also when it sits on the boundary, moving inward).
    """
    s0 = p0 - b
    if s0 == 0.0:
        s0 = d0 if d0 != 0.0 else -(p1 - b)
    sign = 1.0 if s0 > 0.0 else -1.0
    lo = 0.0
    hi = 1.0
    for k in range(1, 17):
        th = k / 16.0
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th * th * (3 - 2 * th)
        h11 = th * th * (th - 1)
        if (h00 * p0 + h10 * d0 + h01 * p1 + h11 * d1 - b) * sign <= 0.0:
            hi = th
            lo = (k - 1) / 16.0
            break
    for _ in range(48):
        th = 0.5 * (lo + hi)
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th * th * (3 - 2 * th)
        h11 = th * th * (th - 1)
        if (h00 * p0 + h10 * d0 + h01 * p1 + h11 * d1 - b) * sign > 0.0:
            lo = th
        else:
            hi = th
    return hi


@njit(cache=True, nogil=True)
def locate_switch(t0, pa, va, pb, vb, rem, b, r, w, prm, shift, A, B, C, stage_cf, K, ytmp, y, yout):
    """Fraction ``theta`` of the sub-step ``[t0, t0 + rem]`` at which p reaches ``b``.

    Cubic Hermite estimate from the step's end points, then Newton on the direct partial RK
    step (kept inside a bracket around the estimate, so grazing double roots cannot pull it
    away).  On return ``yout`` holds the partial step's state at the switch (its p is b to
    ~1e-13); ``y`` is scratch.
    """
    theta = hermite_root(pa, va * rem, pb, vb * rem, b)
    theta0 = theta
    for _ in range(4):
        y[0] = pa
        y[1] = va
        direct_step(t0, y, theta * rem, r, w, prm, shift, A, B, C, stage_cf, K, ytmp, yout)
        g = yout[0] - b
        slope = yout[1] * rem
        if abs(g) <= 1e-13 or slope == 0.0:
            break
        step = g / slope
        if theta - step < 0.5 * theta0 or theta - step > min(1.0, 2.0 * theta0):
            break
        theta -= step
    return theta


@njit(cache=True, nogil=True)
def rk4_period(x, prm, w, h, table, maps, built, shift, A, B, C, ps, rec, rec_off, J):
    """Integrate one mesh period with RK4 on the tabulated grid; returns the end regime.

    Steps that stay in one regime use the affine maps; a step that crosses p = +-1 is split at
    the located switch (Hermite estimate, then Newton on the direct partial step) and finished
    in the new regime with directly evaluated coefficients, so the discontinuous damping never
    sits inside a step and the grid stays aligned with the table.

    With an empty ``ps`` (``(0,)``) no period statistics are gathered (no force evaluations, no
    quadrature, no extrema): the trajectory is bit for bit the same, since the statistics only
    observe it; the basins of attraction iterate the map this way.

    With a 2x2 ``J`` (pass a ``(0, 2)`` array for none) the same loop also carries the exact
    Jacobian of the *discrete* period map, ``J <- (d x_end / d x_start) J``.  It is one loop on
    purpose: the Newton-accelerated steady state and the Floquet analysis then differentiate
    exactly the map the sweeps iterate, with no second copy of the step logic to keep in step.

    * a step inside one regime contributes ``M_n`` (exact: the step is affine);
    * a split step is ``x -> Psi(t_e, t_{n+1} - t_e, (b, Phi_v(t_a, s, x)))`` with the partial
      step length ``s`` fixed implicitly by ``Phi_p(t_a, s, x) = b``; its Jacobian needs
      ``ds/dx = -(dPhi_p/dx) / (dPhi_p/ds)``, the discrete counterpart of the saltation matrix.
      The partial steps' derivatives are complex-step ones (:func:`step_derivatives`).
    """
    n_steps = maps.shape[1]
    record = rec.shape[0] > 0
    jac = J.shape[0] > 0
    stats = ps.shape[0] > 0
    values = stats or record  # Fd at the grid points is wanted
    # the period record is accumulated in locals and stored once at the end: array elements
    # updated in the step loop are reloaded and stored at every step (they may alias the others)
    ifd = ifd2 = ilfd = 0.0
    fdmin = pmin = np.inf
    fdmax = pmax = -np.inf
    mask = 0
    events = 0
    s = C.shape[0]
    stage_cf, K, ytmp, y = stage_workspace(s)
    yout = np.zeros(NSTATE)
    cfe = np.empty((1, NCOEF))  # coefficients at a switch time
    D = np.empty((2, 4))
    Ja = np.empty((2, 2))
    g = np.zeros(2)  # d(switch time within the step) / d(start state of the step)
    p = x[0]
    v = x[1]
    r = regime_of(p)
    if built[r + 1] == 0:
        build_affine_maps(table, h, r, prm, A, B, C, maps[r + 1])
        built[r + 1] = 1
    fd0 = dfd0 = l0 = dl0 = 0.0
    fd1 = dfd1 = l1 = dl1 = 0.0
    if values:
        fd0, dfd0, l0, dl0 = point_values(p, v, r, table, 0, prm)
    if stats:
        fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, p, fd0, r)
    for n in range(n_steps):
        if record:
            rec[rec_off + n, 0] = p
            rec[rec_off + n, 1] = v
            rec[rec_off + n, 2] = fd0
        # the step's map read as scalars, the end's table row as an index: a row slice here
        # costs a reference count pair per step, several times the step's arithmetic
        m0 = maps[r + 1, n, 0]
        m1 = maps[r + 1, n, 1]
        m2 = maps[r + 1, n, 2]
        m3 = maps[r + 1, n, 3]
        p1 = m0 * p + m1 * v + maps[r + 1, n, 4]
        v1 = m2 * p + m3 * v + maps[r + 1, n, 5]
        j1 = 2 * n + 2
        if not leaves(r, p1):
            if values:
                fd1, dfd1, l1, dl1 = point_values(p1, v1, r, table, j1, prm)
            if stats:
                a0, a1, a2 = quad_terms(h, fd0, dfd0, l0, dl0, fd1, dfd1, l1, dl1, shift)
                ifd += a0
                ifd2 += a1
                ilfd += a2
            if jac:
                j00 = m0 * J[0, 0] + m1 * J[1, 0]
                j01 = m0 * J[0, 1] + m1 * J[1, 1]
                j10 = m2 * J[0, 0] + m3 * J[1, 0]
                j11 = m2 * J[0, 1] + m3 * J[1, 1]
                J[0, 0], J[0, 1], J[1, 0], J[1, 1] = j00, j01, j10, j11
            if stats:
                pmin, pmax, mask = observe_step_values(pmin, pmax, mask, p, v, p1, v1, h, r)
        else:
            t_n = n * h
            tau = 0.0
            pa = p
            va = v
            ra = r
            fda, dfda, la, dla = fd0, dfd0, l0, dl0
            pb = p1
            vb = v1
            n_switch = 0
            if jac:
                for i in range(2):
                    g[i] = 0.0
                    for j in range(2):
                        Ja[i, j] = J[i, j]
            while True:
                rem = h - tau
                if n_switch >= MAX_SWITCHES_PER_STEP or not leaves(ra, pb) or rem <= 1e-13 * h:
                    if values:
                        fd1, dfd1, l1, dl1 = point_values(pb, vb, ra, table, j1, prm)
                    if stats:
                        a0, a1, a2 = quad_terms(rem, fda, dfda, la, dla, fd1, dfd1, l1, dl1, shift)
                        ifd += a0
                        ifd2 += a1
                        ilfd += a2
                    if jac:
                        if n_switch == 0:
                            # the full affine step was accepted as is
                            for j in range(2):
                                J[0, j] = m0 * Ja[0, j] + m1 * Ja[1, j]
                                J[1, j] = m2 * Ja[0, j] + m3 * Ja[1, j]
                        elif rem > 1e-13 * h:
                            # last sub-step, switch -> grid point t_{n+1}: its start time moves
                            # with the switch time, its end time does not
                            step_derivatives(t_n + tau, rem, pa, va, ra, w, prm, A, B, C, D)
                            for i in range(2):
                                dt = D[i, 2] - D[i, 3]
                                for j in range(2):
                                    J[i, j] = D[i, 0] * Ja[0, j] + D[i, 1] * Ja[1, j] + dt * g[j]
                        else:
                            for i in range(2):
                                for j in range(2):
                                    J[i, j] = Ja[i, j]
                    if stats and rem > 1e-13 * h:
                        pmin, pmax, mask = observe_step_values(pmin, pmax, mask, pa, va, pb, vb, rem, ra)
                    p1 = pb
                    v1 = vb
                    r = ra
                    break
                b = switch_boundary(ra, pb)
                theta = locate_switch(t_n + tau, pa, va, pb, vb, rem, b, ra, w, prm, shift, A, B, C,
                                      stage_cf, K, ytmp, y, yout)
                ve = yout[1]
                if jac:
                    # switch correction: the partial step length sl is fixed by p(sl) = b
                    sl = theta * rem
                    step_derivatives(t_n + tau, sl, pa, va, ra, w, prm, A, B, C, D)
                    tot00 = D[0, 0] * Ja[0, 0] + D[0, 1] * Ja[1, 0] + D[0, 2] * g[0]
                    tot01 = D[0, 0] * Ja[0, 1] + D[0, 1] * Ja[1, 1] + D[0, 2] * g[1]
                    tot10 = D[1, 0] * Ja[0, 0] + D[1, 1] * Ja[1, 0] + D[1, 2] * g[0]
                    tot11 = D[1, 0] * Ja[0, 1] + D[1, 1] * Ja[1, 1] + D[1, 2] * g[1]
                    ds0 = -tot00 / D[0, 3]
                    ds1 = -tot01 / D[0, 3]
                    Ja[0, 0] = 0.0  # p = b exactly at the switch
                    Ja[0, 1] = 0.0
                    Ja[1, 0] = tot10 + D[1, 3] * ds0
                    Ja[1, 1] = tot11 + D[1, 3] * ds1
                    g[0] += ds0
                    g[1] += ds1
                if stats:
                    t_e = t_n + tau + theta * rem
                    coefficient_row(t_e, w, prm, cfe[0])
                    fde, dfde, le, dle = point_values(b, ve, ra, cfe, 0, prm)
                    a0, a1, a2 = quad_terms(theta * rem, fda, dfda, la, dla, fde, dfde, le, dle, shift)
                    ifd += a0
                    ifd2 += a1
                    ilfd += a2
                    fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, b, fde, ra)
                ra = regime_after(ra, b)
                if stats:
                    events += 1
                    fda, dfda, la, dla = point_values(b, ve, ra, cfe, 0, prm)
                    fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, b, fda, ra)
                tau += theta * rem
                pa = b
                va = ve
                n_switch += 1
                rem = h - tau
                if rem > 1e-13 * h:
                    y[0] = pa
                    y[1] = va
                    direct_step(t_n + tau, y, rem, ra, w, prm, shift, A, B, C, stage_cf, K, ytmp, yout)
                    pb = yout[0]
                    vb = yout[1]
                else:
                    pb = pa
                    vb = va
            if built[r + 1] == 0:
                build_affine_maps(table, h, r, prm, A, B, C, maps[r + 1])
                built[r + 1] = 1
        p = p1
        v = v1
        if values:
            # the step's end values (point_values at (p, v, r), computed above) start the next
            fd0, dfd0, l0, dl0 = fd1, dfd1, l1, dl1
        if stats:
            fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, p, fd0, r)
    if stats:
        ps[PS_IFD] = ifd
        ps[PS_IFD2] = ifd2
        ps[PS_ILFD] = ilfd
        ps[PS_FDMIN] = fdmin
        ps[PS_FDMAX] = fdmax
        ps[PS_PMIN] = pmin
        ps[PS_PMAX] = pmax
        ps[PS_MASK] = float(mask)
        ps[PS_EVENTS] = float(events)
    x[0] = p
    x[1] = v
    return r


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
    between periods; ``ctrl`` holds the controller's constants (:func:`controller`, from the
    tableau's error order), which only :func:`accepted_factor` and :func:`rejected_factor` read.

    FSAL: the last stage of an accepted step is ``f`` at its end point, so it is the next step's
    first stage (Dormand-Prince's B row equals its last A row); it is re-evaluated only where
    the state is reset (start of the period, located contact switch: the regime changes).
    """
    period = 2.0 * np.pi / w
    record = rec.shape[0] > 0
    reset_period_stats(ps)
    s = C.shape[0]
    stage_cf, K, ytmp, y = stage_workspace(s)
    ynew = np.zeros(NSTATE)
    yd = np.zeros(NSTATE)
    cf = np.empty(NCOEF)
    coef = np.empty(P.shape[1])
    y[0] = x[0]
    y[1] = x[1]
    r = regime_of(y[0])
    coefficient_row(0.0, w, prm, cf)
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
            coefficient_row(t + C[i] * h, w, prm, stage_cf[i])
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
                coefficient_row(next_out * period / n_rec, w, prm, cf)
                rec[rec_off + next_out, 0] = yd[0]
                rec[rec_off + next_out, 1] = yd[1]
                rec[rec_off + next_out, 2] = mesh_force(yd[0], yd[1], r, cf[COEF_K], prm)
                next_out += 1
        frac = theta_hit if theta_hit > 0.0 else 1.0
        for q in range(1, 4):
            th = frac * q / 4.0
            dense_eval(y, h, K, P, th, yd)
            coefficient_row(t + th * h, w, prm, cf)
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
            coefficient_row(t_stop, w, prm, cf)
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
        coefficient_row(t, w, prm, cf)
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
