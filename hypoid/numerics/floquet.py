"""The stroboscopic (period) map of the engine's RK4 discretization with its exact Jacobian.

The sweeps integrate a mesh period with :func:`hypoid.numerics.kernels.rk4_period`: affine step maps
``x_{n+1} = M_n x_n + d_n`` inside one contact regime, and steps that cross p = +-1 split at the
located switch.  :func:`period_jacobian` retraces exactly the same steps (it calls the same
engine functions in the same order, so the end state is bit-identical) and carries the Jacobian
of the *discrete* map along:

* a step inside one regime contributes ``M_n`` (exact: the step is affine);
* a split step is ``x -> Psi(t_e, t_{n+1} - t_e, (b, Phi_v(t_a, s, x)))`` with the partial step
  length ``s`` defined implicitly by ``Phi_p(t_a, s, x) = b``.  Its Jacobian needs the derivative
  of the switch time, ``ds/dx = -(dPhi_p/dx) / (dPhi_p/ds)``: this is the discrete counterpart
  of the saltation matrix (for the exact flow it reduces to ``I + (f+ - f-) n^T / (n . f-)``).

The derivatives of one RK4 (partial) step with respect to its state, start time and length are
taken by complex-step differentiation (Squire & Trapp 1998) of a two-state RK4 step that calls
the engine's :func:`~hypoid.numerics.equation.coefficients` and :func:`~hypoid.numerics.equation.acceleration` at
complex arguments: exact to rounding, no truncation error, no step to tune.  So Newton's method
on the period map converges quadratically and the Floquet multipliers are those of the map the
sweeps iterate, which is what makes folds coincide with the sweeps' jumps.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import ETA, NCOEF, NSTATE, TP, acceleration, coefficients, regime_of
from hypoid.numerics.kernels import (MAX_SWITCHES_PER_STEP, NPS, build_affine_maps, direct_step, leaves,
                      locate_switch, regime_after, rk4_period, switch_boundary, tabulate,
                      window_statistics)
from hypoid.numerics.steady import steps_per_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C

#: Imaginary step of the complex-step derivative; any tiny value works (no subtraction occurs).
CSTEP = 1e-30


@njit(cache=True, nogil=True)
def rk4_step2(t0, s, p, v, r, w, prm, A, B, C):
    """One explicit RK step of length ``s`` from time ``t0`` on the state ``(p, v)`` in regime ``r``.

    Generic in the number type: called with complex arguments it yields complex-step
    derivatives.  Same tableau and stage order as the engine's ``direct_step``.
    """
    ns = C.shape[0]
    kp = np.zeros(ns, dtype=np.complex128)
    kv = np.zeros(ns, dtype=np.complex128)
    for i in range(ns):
        yp = p + 0j
        yv = v + 0j
        for m in range(i):
            a = A[i, m]
            if a != 0.0:
                yp += s * a * kp[m]
                yv += s * a * kv[m]
        c, F, k, dk, L, dL = coefficients(t0 + C[i] * s + 0j, w, prm)
        kp[i] = yv
        kv[i] = acceleration(yp, yv, r, c, F, prm)
    ap = 0j
    av = 0j
    for i in range(ns):
        ap += B[i] * kp[i]
        av += B[i] * kv[i]
    return p + s * ap, v + s * av


@njit(cache=True, nogil=True)
def step_derivatives(t0, s, p, v, r, w, prm, A, B, C, out):
    """Derivatives of one RK step's end state: ``out[:, 0:2]`` d/d(p, v), ``out[:, 2]`` d/dt0,
    ``out[:, 3]`` d/ds (rows: p, v), by complex steps of size :data:`CSTEP`."""
    e = CSTEP * 1j
    for q in range(4):
        tq = t0 + (e if q == 2 else 0j)
        sq = s + (e if q == 3 else 0j)
        pq = p + (e if q == 0 else 0j)
        vq = v + (e if q == 1 else 0j)
        p1, v1 = rk4_step2(tq, sq, pq, vq, r, w, prm, A, B, C)
        out[0, q] = p1.imag / CSTEP
        out[1, q] = v1.imag / CSTEP


@njit(cache=True, nogil=True)
def mat_mul(a, b):
    out = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j]
    return out


@njit(cache=True, nogil=True)
def period_jacobian(x, prm, w, h, table, maps, built, A, B, C, J, sw):
    """One mesh period of :func:`hypoid.numerics.kernels.rk4_period`'s map from ``x`` (updated in place)
    with its Jacobian: ``J <- (d x_end / d x_start) J``.  ``sw[0]`` counts the switches.

    Returns the end regime.  The step logic mirrors ``rk4_period`` line by line (statistics
    left out); a test checks that the end states agree bit for bit.
    """
    n_steps = maps.shape[1]
    s_ = C.shape[0]
    stage_cf = np.empty((s_, NCOEF))
    K = np.empty((s_, NSTATE))
    ytmp = np.empty(NSTATE)
    y = np.zeros(NSTATE)
    yout = np.zeros(NSTATE)
    D = np.empty((2, 4))
    Ja = np.empty((2, 2))
    g = np.zeros(2)  # d(switch time within the step) / d(start state of the period)
    p = x[0]
    v = x[1]
    r = regime_of(p)
    if built[r + 1] == 0:
        build_affine_maps(table, h, r, prm, A, B, C, maps[r + 1])
        built[r + 1] = 1
    for n in range(n_steps):
        m = maps[r + 1, n]
        p1 = m[0] * p + m[1] * v + m[4]
        v1 = m[2] * p + m[3] * v + m[5]
        if not leaves(r, p1):
            j00 = m[0] * J[0, 0] + m[1] * J[1, 0]
            j01 = m[0] * J[0, 1] + m[1] * J[1, 1]
            j10 = m[2] * J[0, 0] + m[3] * J[1, 0]
            j11 = m[2] * J[0, 1] + m[3] * J[1, 1]
            J[0, 0], J[0, 1], J[1, 0], J[1, 1] = j00, j01, j10, j11
        else:
            t_n = n * h
            tau = 0.0
            pa = p
            va = v
            ra = r
            pb = p1
            vb = v1
            n_switch = 0
            for i in range(2):
                g[i] = 0.0
                for j in range(2):
                    Ja[i, j] = J[i, j]
            while True:
                rem = h - tau
                if n_switch >= MAX_SWITCHES_PER_STEP or not leaves(ra, pb) or rem <= 1e-13 * h:
                    if n_switch == 0:
                        # the full affine step was accepted as is
                        for j in range(2):
                            J[0, j] = m[0] * Ja[0, j] + m[1] * Ja[1, j]
                            J[1, j] = m[2] * Ja[0, j] + m[3] * Ja[1, j]
                    elif rem > 1e-13 * h:
                        # last sub-step from the switch to the grid point t_{n+1}: its start time
                        # moves with the switch time, its end time does not
                        step_derivatives(t_n + tau, rem, pa, va, ra, w, prm, A, B, C, D)
                        for i in range(2):
                            dt = D[i, 2] - D[i, 3]
                            for j in range(2):
                                J[i, j] = D[i, 0] * Ja[0, j] + D[i, 1] * Ja[1, j] + dt * g[j]
                    else:
                        for i in range(2):
                            for j in range(2):
                                J[i, j] = Ja[i, j]
                    p1 = pb
                    v1 = vb
                    r = ra
                    break
                b = switch_boundary(ra, pb)
                theta = locate_switch(t_n + tau, pa, va, pb, vb, rem, b, ra, w, prm, 0.0, A, B, C,
                                      stage_cf, K, ytmp, y, yout)
                ve = yout[1]
                # switch correction: the partial step length s is fixed by p(s) = b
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
                ra = regime_after(ra, b)
                sw[0] += 1.0
                tau += sl
                pa = b
                va = ve
                n_switch += 1
                rem = h - tau
                if rem > 1e-13 * h:
                    y[0] = pa
                    y[1] = va
                    direct_step(t_n + tau, y, rem, ra, w, prm, 0.0, A, B, C, stage_cf, K, ytmp, yout)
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
    x[0] = p
    x[1] = v
    return r


@njit(cache=True, nogil=True)
def iterate_map(x0, prm, w, n_steps, n_periods, A, B, C):
    """``n_periods`` periods of the RK4 map at frequency ``w`` with ``n_steps`` steps per period.

    Returns ``(x_end, J, switches)`` with ``J`` the Jacobian of the ``n_periods``-fold map.
    """
    h = 2.0 * np.pi / w / n_steps
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    x = x0.copy()
    J = np.eye(2)
    sw = np.zeros(1)
    for _ in range(n_periods):
        period_jacobian(x, prm, w, h, table, maps, built, A, B, C, J, sw)
        if not (np.isfinite(x[0]) and np.isfinite(x[1])):
            break
    return x, J, sw[0]


@njit(cache=True, nogil=True)
def shooting_system(x0, prm, w, n_min, n_periods, dw):
    """Residual ``P^n(x0) - x0``, the monodromy ``J`` and the frequency derivative ``dP^n/dw``.

    The grid ``N = steps_per_period(w, n_min)`` is the sweeps'; ``dP/dw`` is a central difference
    at that fixed ``N`` (the map is smooth in w for fixed N; N itself changes at w = 1/k).
    """
    n_steps = steps_per_period(w, n_min)
    x, J, sw = iterate_map(x0, prm, w, n_steps, n_periods, RK4_A, RK4_B, RK4_C)
    res = x - x0
    dpw = np.zeros(2)
    if dw > 0.0:
        xp, _, _ = iterate_map(x0, prm, w + dw, n_steps, n_periods, RK4_A, RK4_B, RK4_C)
        xm, _, _ = iterate_map(x0, prm, w - dw, n_steps, n_periods, RK4_A, RK4_B, RK4_C)
        for i in range(2):
            dpw[i] = (xp[i] - xm[i]) / (2.0 * dw)
    return res, J, dpw, sw


@njit(cache=True, nogil=True)
def orbit_statistics(x0, prm, w, n_min, n_periods, out):
    """Mesh-force statistics of the orbit through ``x0`` over ``n_periods`` periods, from the
    engine's own period integrator (``rk4_period``) so they equal a sweep's steady numbers.

    ``out`` = (fd_std, fd_mean, fd_min, fd_max, p_min, p_max, mask, switches/period, lfd_mean,
    closing error max|x_n - x0|).
    """
    n_steps = steps_per_period(w, n_min)
    period = 2.0 * np.pi / w
    h = period / n_steps
    shift = (1.0 + prm[ETA]) * prm[TP]
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    pst = np.empty((n_periods, NPS))
    empty = np.zeros((0, 3))
    x = x0.copy()
    for j in range(n_periods):
        rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pst[j], empty, 0)
    (out[0], out[1], out[2], out[3], out[4], out[5], mask, out[7], out[8]) = window_statistics(
        pst, 0, n_periods, period, shift)
    out[6] = mask
    out[9] = max(abs(x[0] - x0[0]), abs(x[1] - x0[1]))
