"""Which attractor a batch of initial states settles on: the kernel behind basins of attraction.

Every start state is iterated with the sweeps' own period map
(:func:`hypoid.numerics.kernels.rk4_period`: same grid, same located contact switches) until it
stays within a capture radius of one of the given attractors' stroboscopic points for
:data:`CONFIRM` consecutive periods, blows up, or runs out of periods ("other": a non-periodic
attractor, one not in the list, or a transient slower than the budget).

The coefficient table and the affine step maps of all three contact regimes are built once per
call and only read afterwards, so one call serves a whole cell of the grid and calls on other
threads never share mutable state (the kernel releases the GIL: threads use every core).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.kernels import NPS, build_affine_maps, rk4_period, tabulate
from hypoid.numerics.steady import DIVERGENCE_BOUND, steps_per_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C

#: Labels besides the attractors' indices 0, 1, ...
OTHER = -1
DIVERGED = -2
#: Consecutive periods inside the capture radius before a state counts as settled.
CONFIRM = 3


@njit(cache=True, nogil=True)
def settle_states(prm, w, n_min, starts, att_points, att_sizes, max_periods, capture, labels, periods):
    """Label each row of ``starts`` (``(n, 2)``: p, p' at phase 0) by the attractor it settles on.

    ``att_points[a, j]`` is the j-th stroboscopic point of attractor ``a`` (``att_sizes[a]`` of
    them: its period).  A state is captured by ``a`` when it lies within ``capture (1 + |x|)``
    (max norm) of one of ``a``'s points for :data:`CONFIRM` consecutive periods.  Fills
    ``labels[i]`` (attractor index, :data:`OTHER` or :data:`DIVERGED`) and ``periods[i]`` (mesh
    periods integrated).
    """
    n_steps = steps_per_period(w, n_min)
    h = 2.0 * np.pi / w / n_steps
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    built = np.ones(3, dtype=np.int64)
    for r in range(-1, 2):
        build_affine_maps(table, h, r, prm, RK4_A, RK4_B, RK4_C, maps[r + 1])
    ps = np.empty(NPS)
    empty = np.zeros((0, 3))
    nojac = np.zeros((0, 2))
    x = np.empty(2)
    n_att = att_points.shape[0]
    for i in range(starts.shape[0]):
        x[0] = starts[i, 0]
        x[1] = starts[i, 1]
        label = OTHER
        last = -1
        count = 0
        k = 0
        while k < max_periods:
            rk4_period(x, prm, w, h, table, maps, built, 0.0, RK4_A, RK4_B, RK4_C, ps, empty, 0, nojac)
            k += 1
            if not (np.isfinite(x[0]) and np.isfinite(x[1])) or abs(x[0]) > DIVERGENCE_BOUND:
                label = DIVERGED
                break
            radius = capture * (1.0 + max(abs(x[0]), abs(x[1])))
            hit = -1
            for a in range(n_att):
                for j in range(att_sizes[a]):
                    if max(abs(x[0] - att_points[a, j, 0]), abs(x[1] - att_points[a, j, 1])) <= radius:
                        hit = a
                        break
                if hit >= 0:
                    break
            if hit >= 0 and hit == last:
                count += 1
            elif hit >= 0:
                count = 1
            else:
                count = 0
            last = hit
            if count >= CONFIRM:
                label = hit
                break
        labels[i] = label
        periods[i] = k
