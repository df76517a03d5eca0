"""The stroboscopic (period) map of the engine's RK4 discretization with its exact Jacobian.

The sweeps integrate a mesh period with :func:`hypoid.numerics.rk4.rk4_period`: affine step maps
``x_{n+1} = M_n x_n + d_n`` inside one contact regime, and steps that cross p = +-1 split at the
located switch.  The same function, given a 2x2 Jacobian argument, also carries the exact
Jacobian of that *discrete* map (the affine steps contribute ``M_n``; a split step contributes
the discrete counterpart of the saltation matrix, through the derivative of the switch time).
:func:`period_jacobian` is that call; there is no second copy of the step loop.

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

from hypoid.numerics.equation import ETA, TP
from hypoid.numerics.period_stats import NPS, PS_EVENTS, window_statistics
from hypoid.numerics.period_table import steps_per_period, tabulate
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C

@njit(cache=True, nogil=True)
def period_jacobian(x, prm, w, h, table, maps, built, A, B, C, J, sw):
    """One mesh period of the RK4 map from ``x`` (updated in place) with its Jacobian:
    ``J <- (d x_end / d x_start) J``.  ``sw[0]`` counts the switches.  Returns the end regime.

    This is :func:`hypoid.numerics.rk4.rk4_period` itself with its Jacobian option on, so the map
    differentiated here is the sweeps' map by construction.
    """
    ps = np.empty(NPS)
    r = rk4_period(x, prm, w, h, table, maps, built, 0.0, A, B, C, ps, np.zeros((0, 3)), 0, J)
    sw[0] += ps[PS_EVENTS]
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
        rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, pst[j], empty, 0,
                   np.zeros((0, 2)))
    (out[0], out[1], out[2], out[3], out[4], out[5], mask, out[7], out[8]) = window_statistics(
        pst, 0, n_periods, period, shift)
    out[6] = mask
    out[9] = max(abs(x[0] - x0[0]), abs(x[1] - x0[1]))
