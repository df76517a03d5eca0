"""In-step extrema of p and the always-in-contact (linear) periodic orbit.

Grazing is a non-smooth event: the orbit touches p = 1 at one instant, almost never at a grid
point of the fixed-step RK4.  Read off the grid at 256 steps per period, p_min is off by up to
~A (w h)^2 / 8 (a few 1e-4 for the resonant amplitudes here).  Inside a step the engine's state is
a smooth function of time; the cubic Hermite interpolant built from the step's end values and
slopes (p, p' at both ends) reproduces it to O(h^4) (~1e-9 A at 256 steps), so its extremum is
the in-step extremum to well below the integrator's own error.

:func:`contact_orbit` solves the period map of the drive-contact regime directly (it is affine
there: ``x = Phi x + c``) and scans its steps with :func:`hermite_extrema`.  While that orbit
stays at p >= 1 it *is* the periodic response of the backlash equation (the equation is linear
there), so ``p_min = 1`` of this orbit is the exact grazing condition.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.contact_shortcut import affine_period_map
from hypoid.numerics.period_stats import NPS, PS_PMAX, PS_PMIN, hermite_extrema
from hypoid.numerics.period_table import build_affine_maps, steps_per_period, tabulate
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C


@njit(cache=True, nogil=True)
def contact_orbit(prm, w, n_min, out):
    """The drive-contact (linear) periodic orbit of the RK4 map at ``w`` and its extrema.

    ``out`` = (p_min, t_min, p_max, t_max, p0, v0, |mu|_max): the in-step extrema of p over one
    period (Hermite), their times, the orbit's state at phase 0 and the largest Floquet
    multiplier modulus of the linear map (< 1: the linear orbit is stable).
    """
    n = steps_per_period(w, n_min)
    h = 2.0 * np.pi / w / n
    table = tabulate(w, prm, n)
    maps = np.zeros((n, 6))
    build_affine_maps(table, h, 1, prm, RK4_A, RK4_B, RK4_C, maps)
    a00, a01, a10, a11, c0, c1, _ = affine_period_map(maps)
    # (I - Phi) x = c
    m00 = 1.0 - a00
    m01 = -a01
    m10 = -a10
    m11 = 1.0 - a11
    det = m00 * m11 - m01 * m10
    p = (m11 * c0 - m01 * c1) / det
    v = (-m10 * c0 + m00 * c1) / det
    out[4] = p
    out[5] = v
    tr = a00 + a11
    dt = a00 * a11 - a01 * a10
    disc = tr * tr - 4.0 * dt
    if disc >= 0.0:
        sq = np.sqrt(disc)
        out[6] = max(abs(0.5 * (tr + sq)), abs(0.5 * (tr - sq)))
    else:
        out[6] = np.sqrt(abs(dt))
    pmin = np.inf
    pmax = -np.inf
    tmin = 0.0
    tmax = 0.0
    for k in range(n):
        m = maps[k]
        p1 = m[0] * p + m[1] * v + m[4]
        v1 = m[2] * p + m[3] * v + m[5]
        lo, tlo, hi, thi = hermite_extrema(p, v * h, p1, v1 * h)
        if lo < pmin:
            pmin = lo
            tmin = (k + tlo) * h
        if hi > pmax:
            pmax = hi
            tmax = (k + thi) * h
        p = p1
        v = v1
    out[0] = pmin
    out[1] = tmin
    out[2] = pmax
    out[3] = tmax


@njit(cache=True, nogil=True)
def contact_pmin_scan(prm, ws, n_min, out):
    """:func:`contact_orbit`'s ``p_min`` (``out[:, 0]``) and ``|mu|_max`` (``out[:, 1]``) at
    every frequency of ``ws``: one call for a whole frequency scan."""
    buf = np.empty(7)
    for i in range(ws.shape[0]):
        contact_orbit(prm, ws[i], n_min, buf)
        out[i, 0] = buf[0]
        out[i, 1] = buf[6]


@njit(cache=True, nogil=True)
def map_points(X, prm, w, n_steps, out_x, out_J, out_p):
    """One period of the RK4 map with its exact Jacobian from each start state ``X[k]``, all at
    the same ``(prm, w)``: the coefficient table and the affine step maps are built once and
    shared, which is most of a period's cost.  ``out_p[k]`` = (p_min, p_max) over that period,
    the in-step (Hermite) extrema of :func:`hypoid.numerics.rk4.rk4_period`'s own record.
    Used for the finite differences in the state of the fold / period-doubling / back-grazing
    systems.  The loop is :func:`~hypoid.numerics.rk4.rk4_period` itself with its Jacobian
    option on (as :func:`hypoid.numerics.floquet.period_jacobian`)."""
    h = 2.0 * np.pi / w / n_steps
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    ps = np.empty(NPS)
    no_record = np.zeros((0, 3))
    for k in range(X.shape[0]):
        x = X[k].copy()
        J = np.eye(2)
        rk4_period(x, prm, w, h, table, maps, built, 0.0, RK4_A, RK4_B, RK4_C, ps, no_record, 0, J)
        out_x[k, 0] = x[0]
        out_x[k, 1] = x[1]
        out_p[k, 0] = ps[PS_PMIN]
        out_p[k, 1] = ps[PS_PMAX]
        for i in range(2):
            for j in range(2):
                out_J[k, i, j] = J[i, j]
