"""Which attractor a batch of initial states settles on: the kernel behind basins of attraction.

Every start state is iterated with the sweeps' own period map
(:func:`hypoid.numerics.rk4.rk4_period`: same grid, same located contact switches), without
period statistics (they only observe the trajectory, which is bit for bit the same), until it is
captured by one of the given stable periodic attractors, blows up, or runs out of periods
("other": a non-periodic attractor, one not in the list, or a transient slower than the budget).

Capture is early and checked.  Around each stroboscopic point ``x*`` of a period-m attractor
with period-m Jacobian ``M`` the Lyapunov form ``P`` (``M^T P M - P = -I``, scaled to a largest
eigenvalue of 1) measures distance, ``|d|_P = sqrt(d^T P d)``, in which the linearised map
strictly contracts.  :func:`capture_region` finds the largest radius ``R`` (halving from
:data:`START_RADIUS`) for which the engine's own m-period map sends a dense ring of the ellipse
``|x - x*|_P = R`` into ``|x - x*|_P <= q R`` with ``q`` halfway between the linear contraction
and 1.  The map is a homeomorphism of the phase plane (a flow map), so the whole ellipse then maps
into itself.  A state is captured when it lies inside an ellipse and, m periods later, inside it
again and closer (the exact check: the engine's map, not the linearisation, did contract it).

The coefficient table and the affine step maps of all three contact regimes are built once per
call and only read afterwards, so one call serves a whole cell of the grid and calls on other
threads never share mutable state (the kernel releases the GIL: threads use every core).
"""
from __future__ import annotations

import numpy as np
from numba import njit
from scipy.linalg import solve_discrete_lyapunov

from hypoid.numerics.floquet import iterate_map
from hypoid.numerics.period_table import build_affine_maps, steps_per_period, tabulate
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.solver_layout import DIVERGENCE_BOUND
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C

#: Labels besides the attractors' indices 0, 1, ...
OTHER = -1
DIVERGED = -2
#: First capture radius tried (P-norm, in half backlashes b); halved until the ring check passes.
START_RADIUS = 8.0
#: Points on the ring of the capture check.
RING_POINTS = 96


def lyapunov_form(M: np.ndarray) -> tuple[np.ndarray, float]:
    """A quadratic form ``P`` (largest eigenvalue 1) in which ``M`` contracts, and the
    contraction factor ``||M||_P < 1``.

    ``P`` solves ``(M/s)^T P (M/s) - P = -I``; the plain ``s = 1`` can leave ``||M||_P`` close to
    1 for a non-normal ``M``, while ``s`` just above the spectral radius ``rho`` tends to the
    eigenbasis form with ``||M||_P -> rho``: the best of a few ``s`` is kept.
    """
    M = np.asarray(M, float)
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    best = None
    for s in (1.0, 0.5 * (1.0 + rho), rho + 0.2 * (1.0 - rho), rho + 0.05 * (1.0 - rho)):
        P = solve_discrete_lyapunov(M.T / s, np.eye(2))
        P = 0.5 * (P + P.T)
        P /= np.max(np.linalg.eigvalsh(P))
        # ||M||_P = sqrt(largest eigenvalue of P^-1 M^T P M)
        c = float(np.sqrt(np.max(np.real(np.linalg.eigvals(np.linalg.solve(P, M.T @ P @ M))))))
        if best is None or c < best[1]:
            best = (P, c)
    return best


def capture_region(prm, w, n_min, points, n_periods, floor, exclude=None, start_radius=START_RADIUS):
    """The capture ellipses of one period-``n_periods`` attractor with stroboscopic ``points``.

    Returns ``(metric, radius)``: ``metric[j] = (P00, P01, P11)`` of point j and ``radius[j]``
    its P-norm radius, at least ``floor`` (the plain tolerance, where the linearisation rules).
    No ellipse reaches past half the distance to a point of ``exclude`` (``(k, 2)``: the other
    attractors' points).  ``start_radius=0`` gives
    the plain tolerance alone (the capture of the previous kernel, kept to compare against).
    """
    n_steps = steps_per_period(w, n_min)
    metric = np.zeros((len(points), 3))
    radius = np.zeros(len(points))
    th = 2.0 * np.pi * np.arange(RING_POINTS) / RING_POINTS
    ring = np.stack([np.cos(th), np.sin(th)], axis=1)
    for j, x in enumerate(points):
        x = np.asarray(x, float)
        _, M, _ = iterate_map(x.copy(), prm, w, n_steps, n_periods, RK4_A, RK4_B, RK4_C)
        P, c = lyapunov_form(M)
        metric[j] = P[0, 0], P[0, 1], P[1, 1]
        q = 0.5 * (1.0 + c)
        L = np.linalg.cholesky(P)  # P = L L^T: x* + R L^-T u lies on the ring |.|_P = R
        dirs = np.linalg.solve(L.T, ring.T).T
        R = start_radius
        if exclude is not None and len(exclude):
            d = np.asarray(exclude, float) - x
            R = min(R, 0.5 * float(np.sqrt(np.min(np.einsum("ki,ij,kj->k", d, P, d)))))
        while R > floor:
            ys = x + R * dirs
            map_states(prm, w, n_min, ys, n_periods)
            d = ys - x
            if np.all(np.isfinite(d)) and np.all(np.einsum("ki,ij,kj->k", d, P, d) <= (q * R) ** 2):
                break
            R *= 0.5
        radius[j] = max(R, floor)
    return metric, radius


@njit(cache=True, nogil=True)
def period_map_setup(prm, w, n_min):
    """Step length, coefficient table and affine maps of all regimes: read-only afterwards."""
    n_steps = steps_per_period(w, n_min)
    h = 2.0 * np.pi / w / n_steps
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    for r in range(-1, 2):
        build_affine_maps(table, h, r, prm, RK4_A, RK4_B, RK4_C, maps[r + 1])
    return h, table, maps


@njit(cache=True, nogil=True)
def map_states(prm, w, n_min, states, n_periods):
    """``n_periods`` periods of the engine's map from each row of ``states`` (in place)."""
    h, table, maps = period_map_setup(prm, w, n_min)
    built = np.ones(3, dtype=np.int64)
    x = np.empty(2)
    for i in range(states.shape[0]):
        x[0] = states[i, 0]
        x[1] = states[i, 1]
        for _ in range(n_periods):
            rk4_period(x, prm, w, h, table, maps, built, 0.0, RK4_A, RK4_B, RK4_C, np.empty(0),
                       np.zeros((0, 3)), 0, np.zeros((0, 2)))
        states[i, 0] = x[0]
        states[i, 1] = x[1]


@njit(cache=True, nogil=True)
def p_distance(x, pt, mt):
    d0 = x[0] - pt[0]
    d1 = x[1] - pt[1]
    return np.sqrt(mt[0] * d0 * d0 + 2.0 * mt[1] * d0 * d1 + mt[2] * d1 * d1)


@njit(cache=True, nogil=True)
def settle_states(prm, w, n_min, starts, att_points, att_sizes, att_metric, att_radius, max_periods,
                  labels, periods):
    """Label each row of ``starts`` (``(n, 2)``: p, p' at phase 0) by the attractor it settles on.

    ``att_points[a, j]`` is the j-th stroboscopic point of attractor ``a`` (``att_sizes[a]`` of
    them: its period), ``att_metric[a, j]`` its capture form ``(P00, P01, P11)`` and
    ``att_radius[a, j]`` its capture radius (:func:`capture_region`).  A state inside the ellipse
    of point j is captured when, ``att_sizes[a]`` periods later, it is inside again and closer.
    Fills ``labels[i]`` (attractor index, :data:`OTHER` or :data:`DIVERGED`) and ``periods[i]``
    (mesh periods integrated).
    """
    h, table, maps = period_map_setup(prm, w, n_min)
    built = np.ones(3, dtype=np.int64)
    no_stats = np.empty(0)
    no_record = np.zeros((0, 3))
    no_jacobian = np.zeros((0, 2))
    x = np.empty(2)
    n_att = att_points.shape[0]
    for i in range(starts.shape[0]):
        x[0] = starts[i, 0]
        x[1] = starts[i, 1]
        label = OTHER
        pa = -1  # attractor whose ellipse the state entered, its point, distance, period
        pj = 0
        pd = 0.0
        pk = 0
        k = 0
        while k < max_periods:
            rk4_period(x, prm, w, h, table, maps, built, 0.0, RK4_A, RK4_B, RK4_C, no_stats,
                       no_record, 0, no_jacobian)
            k += 1
            if not (np.isfinite(x[0]) and np.isfinite(x[1])) or abs(x[0]) > DIVERGENCE_BOUND:
                label = DIVERGED
                break
            if pa >= 0 and k == pk + att_sizes[pa]:
                d = p_distance(x, att_points[pa, pj], att_metric[pa, pj])
                if d <= att_radius[pa, pj] and d < pd:
                    label = pa
                    break
                pa = -1
            if pa < 0:
                for a in range(n_att):
                    for j in range(att_sizes[a]):
                        d = p_distance(x, att_points[a, j], att_metric[a, j])
                        if d <= att_radius[a, j]:
                            pa = a
                            pj = j
                            pd = d
                            pk = k
                            break
                    if pa >= 0:
                        break
        labels[i] = label
        periods[i] = k
