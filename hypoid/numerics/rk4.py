"""The fixed-step RK4 period: one mesh period on the tabulated grid (affine step maps inside a
regime), with each contact switch located inside its step and, as an option, the exact Jacobian
of the discrete period map.

It integrates one mesh period from local time 0 (the coefficients are T-periodic, so period k
starts at the same phase as period 0) and fills the per-period record
(:mod:`hypoid.numerics.period_stats`) the steady-state driver (:mod:`hypoid.numerics.steady`)
combines.  Everything is module level with ``cache=True, nogil=True`` so threads run branches in
parallel and warm processes start at once.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import NCOEF, NSTATE, coefficient_row, harmonic_phasors, regime_of
from hypoid.numerics.period_stats import (
    NPS,
    PS_EVENTS,
    PS_FDMAX,
    PS_FDMIN,
    PS_IFD,
    PS_IFD2,
    PS_ILFD,
    PS_MASK,
    PS_PMAX,
    PS_PMIN,
    observe_step_mask,
    observe_step_values,
    observe_values,
    quad_terms,
)
from hypoid.numerics.period_table import build_affine_maps, point_values
from hypoid.numerics.regimes import leaves, regime_after, regime_bit, switch_boundary
from hypoid.numerics.runge_kutta import direct_step, stage_workspace, step_derivatives


#: Empty record / Jacobian arguments of :func:`rk4_period` for Python callers (0 rows switch
#: them off; jitted callers make their own: numba freezes globals read-only).
NO_RECORD = np.zeros((0, 3))
NO_JACOBIAN = np.zeros((0, 2))

#: Switches allowed inside one step before the step is accepted as is (grazing chatter guard).
MAX_SWITCHES_PER_STEP = 8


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
def locate_switch(t0, pa, va, pb, vb, rem, b, r, w, prm, phasors, shift, A, B, C, stage_cf, K, ytmp, y, yout):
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
        direct_step(t0, y, theta * rem, r, w, prm, phasors, shift, A, B, C, stage_cf, K, ytmp, yout)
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
    observe it; the basins of attraction iterate the map this way.  With the record's tail
    ``ps = record[PS_MASK:]`` (:data:`~hypoid.numerics.period_stats.REGIME_RECORD` long) only
    the regime record is kept, the mask and switch count equal to the whole record's: the steady
    loop's transient periods.

    With a 2x2 ``J`` (pass a ``(0, 2)`` array for none) the same loop also carries the exact
    Jacobian of the *discrete* period map, ``J <- (d x_end / d x_start) J``.  It is one loop on
    purpose: the Newton-accelerated steady state and the Floquet analysis then differentiate
    exactly the map the sweeps iterate, with no second copy of the step logic to keep in step.

    * a step inside one regime contributes ``M_n`` (exact: the step is affine);
    * a split step is ``x -> Psi(t_e, t_{n+1} - t_e, (b, Phi_v(t_a, s, x)))`` with the partial
      step length ``s`` fixed implicitly by ``Phi_p(t_a, s, x) = b``; its Jacobian needs
      ``ds/dx = -(dPhi_p/dx) / (dPhi_p/ds)``, the discrete counterpart of the saltation matrix.
      The partial steps' derivatives are complex-step ones
      (:func:`~hypoid.numerics.runge_kutta.step_derivatives`).
    """
    n_steps = maps.shape[1]
    record = rec.shape[0] > 0
    jac = J.shape[0] > 0
    regime = ps.shape[0] > 0  # the regimes visited and the switch count
    stats = ps.shape[0] == NPS  # and the force integrals and extremes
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
    # the harmonics' phasors for the coefficients at switch times, computed at the first switch
    # (a period in one regime needs none)
    phasors = np.empty((4, 0, 2))
    have_phasors = False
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
    elif regime:
        mask |= regime_bit(r)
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
            elif regime:
                mask = observe_step_mask(mask, p, v, p1, v1, h, r)
        else:
            if not have_phasors:
                phasors = harmonic_phasors(prm)
                have_phasors = True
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
                            step_derivatives(t_n + tau, rem, pa, va, ra, w, prm, phasors, A, B, C, D)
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
                    elif regime and rem > 1e-13 * h:
                        mask = observe_step_mask(mask, pa, va, pb, vb, rem, ra)
                    p1 = pb
                    v1 = vb
                    r = ra
                    break
                b = switch_boundary(ra, pb)
                theta = locate_switch(t_n + tau, pa, va, pb, vb, rem, b, ra, w, prm, phasors, shift, A, B, C,
                                      stage_cf, K, ytmp, y, yout)
                ve = yout[1]
                if jac:
                    # switch correction: the partial step length sl is fixed by p(sl) = b
                    sl = theta * rem
                    step_derivatives(t_n + tau, sl, pa, va, ra, w, prm, phasors, A, B, C, D)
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
                    coefficient_row(t_e, w, prm, phasors, cfe[0])
                    fde, dfde, le, dle = point_values(b, ve, ra, cfe, 0, prm)
                    a0, a1, a2 = quad_terms(theta * rem, fda, dfda, la, dla, fde, dfde, le, dle, shift)
                    ifd += a0
                    ifd2 += a1
                    ilfd += a2
                    fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, b, fde, ra)
                ra = regime_after(ra, b)
                if regime:
                    events += 1
                if stats:
                    fda, dfda, la, dla = point_values(b, ve, ra, cfe, 0, prm)
                    fdmin, fdmax, pmin, pmax, mask = observe_values(fdmin, fdmax, pmin, pmax, mask, b, fda, ra)
                elif regime:
                    mask |= regime_bit(ra)
                tau += theta * rem
                pa = b
                va = ve
                n_switch += 1
                rem = h - tau
                if rem > 1e-13 * h:
                    y[0] = pa
                    y[1] = va
                    direct_step(t_n + tau, y, rem, ra, w, prm, phasors, shift, A, B, C, stage_cf, K, ytmp, yout)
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
    if regime:
        tail = ps.shape[0] - NPS  # 0 for the whole record, -PS_MASK for its tail
        ps[PS_MASK + tail] = float(mask)
        ps[PS_EVENTS + tail] = float(events)
    x[0] = p
    x[1] = v
    return r
