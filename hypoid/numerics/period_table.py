"""One mesh period on the fixed RK4 grid, as data: the coefficient table, the per-regime affine
step maps built from it, and the mesh-force values at a table row.

The periodic coefficients depend only on the phase within a mesh period, so with a fixed step
h = T/N they are tabulated at the step and half-step times: once per step count with the frequency
factored out (:func:`unit_table`), then scaled to each frequency (:func:`tabulate`).
Within one contact regime the equation is linear, so one RK4 step is an affine map of the state
(:func:`build_affine_maps`); stepping inside a regime is then a 2x2 multiply-add with no
coefficient evaluation (:func:`hypoid.numerics.rk4.rk4_period`).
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
    NUNIT,
    acceleration,
    coefficient_table,
    grid_phases,
    unit_coefficient_table,
    mesh_force,
    mesh_force_rate,
)


@njit(cache=True, nogil=True)
def steps_per_period(w, n_min):
    """Grid steps per mesh period: ``n_min`` for w >= 1, more below so h <= 2 pi / n_min."""
    return int(n_min) * max(1, int(np.ceil(1.0 / w - 1e-12)))


#: A ``unit`` argument that names no table (the callee computes its own): numba freezes
#: globals read-only, so jitted callers make their own empty array.
NO_UNIT_TABLE = np.zeros((0, NUNIT))


@njit(cache=True, nogil=True)
def unit_table(prm, n_steps):
    """The step count's coefficient rows with the frequency factored out
    (:func:`~hypoid.numerics.equation.unit_coefficient_table`): shared by every frequency with
    ``n_steps`` steps per period."""
    unit = np.empty((2 * n_steps + 1, NUNIT))
    unit_coefficient_table(prm, grid_phases(n_steps), unit)
    return unit


@njit(cache=True, nogil=True)
def frequency_table(w, unit):
    """Coefficient rows at the 2N+1 step and half-step times of one mesh period at ``w``, from
    its step count's :func:`unit_table`."""
    table = np.empty((unit.shape[0], NCOEF))
    coefficient_table(w, unit, table)
    return table


@njit(cache=True, nogil=True)
def tabulate(w, prm, n_steps):
    """Coefficient rows at the 2N+1 step and half-step times of one mesh period."""
    return frequency_table(w, unit_table(prm, n_steps))


@njit(cache=True, nogil=True)
def linear_fields(table, r, prm, out):
    """The velocity row of ``f(t_j, y) = A_j y + b_j`` at every table row in regime ``r``:
    ``out[j] = (A10, A11, b1)``.

    Within one regime the equation is linear in ``(p, v)``: ``p' = v`` (the first row, ``(0, 1 |
    0)``, the same everywhere) and ``v' =`` :func:`~hypoid.numerics.equation.acceleration`, whose
    matrix row and offset are read off at the origin and the two unit vectors (exact: it is
    affine there), so the equation is still written in one place.  The table is indexed, not
    sliced per row (a slice in a loop costs a reference count pair, more than the arithmetic here).
    """
    for j in range(out.shape[0]):
        c = table[j, COEF_C]
        F = table[j, COEF_F]
        a0 = acceleration(0.0, 0.0, r, c, F, prm)
        out[j, 0] = acceleration(1.0, 0.0, r, c, F, prm) - a0
        out[j, 1] = acceleration(0.0, 1.0, r, c, F, prm) - a0
        out[j, 2] = a0


@njit(cache=True, nogil=True)
def build_affine_maps(table, h, r, prm, A, B, C, maps):
    """Affine maps ``x_{n+1} = M_n x_n + d_n`` of one RK4 step in regime ``r``.

    Within one regime the equation is linear in ``(p, v)``, ``f = A(t) y + b(t)``
    (:func:`linear_fields`), so the generic RK step is affine and its map follows from the
    stages carried as affine functions of the start state: ``K_i = A(t_i) Y_i + b(t_i)`` with
    ``Y_i = y + h sum_j A[i, j] K_j``, all 2x2 matrix algebra (``maps[n] = (M00, M01, M10, M11,
    d0, d1)``); stepping is then a 2x2 multiply-add, with no coefficient evaluation.  Since
    ``p' = v``, a stage's first row is its ``Y``'s second (no products with the constant row; the
    same numbers as the full product, which only adds zeros and multiplies by one).  All arrays
    are indexed element-wise (no row slices in the loop: see :func:`linear_fields`).
    """
    s = C.shape[0]
    lin = np.empty((table.shape[0], 3))
    linear_fields(table, r, prm, lin)
    row = np.empty(s, dtype=np.int64)  # stage i reads table row 2 n + row[i] (t_n + C[i] h)
    for i in range(s):
        row[i] = int(round(2.0 * C[i]))
    # stage i as an affine function of y: K_i = [[K[i,0], K[i,1]], [K[i,2], K[i,3]]] y + K[i,4:6];
    # Y_i = y + h sum_m A[i, m] K_m likewise (matrix part y00..y11, offset yd0, yd1)
    K = np.empty((s, 6))
    for n in range(maps.shape[0]):
        m00, m01, m10, m11, d0, d1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for i in range(s):
            y00, y01, y10, y11, yd0, yd1 = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
            for m in range(i):
                a = A[i, m]
                if a != 0.0:
                    c = h * a
                    y00 += c * K[m, 0]
                    y01 += c * K[m, 1]
                    y10 += c * K[m, 2]
                    y11 += c * K[m, 3]
                    yd0 += c * K[m, 4]
                    yd1 += c * K[m, 5]
            q = 2 * n + row[i]
            f2 = lin[q, 0]
            f3 = lin[q, 1]
            k2 = f2 * y00 + f3 * y10
            k3 = f2 * y01 + f3 * y11
            k5 = f2 * yd0 + f3 * yd1 + lin[q, 2]
            K[i, 0] = y10
            K[i, 1] = y11
            K[i, 2] = k2
            K[i, 3] = k3
            K[i, 4] = yd1
            K[i, 5] = k5
            b = B[i]
            m00 += b * y10
            m01 += b * y11
            m10 += b * k2
            m11 += b * k3
            d0 += b * yd1
            d1 += b * k5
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
