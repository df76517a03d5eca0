"""A branch of a frequency sweep: the frequencies solved in order, each from the previous point's
end state (continuation), with the first Newton solve of each point seeded from the points before.

:func:`sweep_branch` is what ``hypoid.sweep`` runs once per direction (on two threads: the
kernels release the GIL); :func:`sweep_branch_after` continues a branch in chunks (progress) with
the same result as one call.  Each point is :func:`hypoid.numerics.steady.solve_frequency_sampled`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import ETA, NUNIT, TP
from hypoid.numerics.period_table import steps_per_period, unit_table
from hypoid.numerics.solver_layout import (
    METHOD_RK4,
    NSTAT,
    STATUS_DIVERGED,
    STATUS_OK,
    ST_IMPACT,
    ST_PERIOD,
    ST_STATUS,
    S_METHOD,
    S_SAMPLES,
    S_STEPS,
)
from hypoid.numerics.steady import solve_frequency_sampled


@njit(cache=True, nogil=True)
def sweep_branch(prm, frequencies, x0, settings):
    """Solve the frequencies in the given order, each from the previous end state.

    A diverged point restarts the next one from the static deflection (so one blow-up does not
    poison the branch).  Returns ``(stats[n, NSTAT], end_states[n, 2], samples[n, K, 2])``
    with K = ``settings[S_SAMPLES]`` stroboscopic samples per point
    (:func:`~hypoid.numerics.steady.solve_frequency_sampled`).
    """
    return sweep_branch_after(prm, frequencies, x0, settings, np.empty(0), np.empty((0, NSTAT)), np.empty((0, 2)))


@njit(cache=True, nogil=True)
def sweep_branch_after(prm, frequencies, x0, settings, prev_w, prev_stats, prev_ends):
    """:func:`sweep_branch` continuing a branch after the points ``prev_w`` (frequencies, in sweep
    order; up to the last two are read) with their ``prev_stats`` rows and ``prev_ends`` states, as
    if one call had swept them all: a sweep in chunks (progress) gives the same result as one in
    a single call, since each point's first Newton solve is seeded from the two points before.
    ``x0`` is the start state (normally ``prev_ends[-1]``, or the static state after a diverged
    point).  Returns the new points' ``(stats, end_states, samples)``."""
    k = min(2, prev_w.shape[0])
    n = frequencies.shape[0]
    w_all = np.empty(k + n)
    out = np.empty((k + n, NSTAT))
    ends = np.empty((k + n, 2))
    for j in range(k):
        w_all[j] = prev_w[prev_w.shape[0] - k + j]
        out[j] = prev_stats[prev_stats.shape[0] - k + j]
        ends[j] = prev_ends[prev_ends.shape[0] - k + j]
    for j in range(n):
        w_all[k + j] = frequencies[j]
    samples = np.empty((n, int(settings[S_SAMPLES]), 2))
    x = x0.copy()
    unit = np.empty((0, NUNIT))  # the unit_table of the current step count, shared while it holds
    guess = np.empty(2)
    none = np.empty(0)
    for i in range(k, k + n):
        n_steps = steps_per_period(w_all[i], settings[S_STEPS])
        if settings[S_METHOD] == METHOD_RK4 and unit.shape[0] != 2 * n_steps + 1:
            unit = unit_table(prm, n_steps)
        # the first Newton solve is told the previous point's period, and starts from the orbit
        # extrapolated from the two points before when both are period-1 orbits of one impact type
        # (an end state is the orbit's point at t = 0 mod T, so the two are comparable)
        order = int(out[i - 1, ST_PERIOD]) if i > 0 and out[i - 1, ST_STATUS] == STATUS_OK else 1
        extrapolate = (i >= 2 and order == 1 and out[i - 2, ST_STATUS] == STATUS_OK and out[i - 2, ST_PERIOD] == 1
                       and out[i - 1, ST_IMPACT] == out[i - 2, ST_IMPACT])
        if extrapolate:
            dw = w_all[i - 1] - w_all[i - 2]
            f = (w_all[i] - w_all[i - 1]) / dw if dw != 0.0 else 0.0
            extrapolate = 0.0 < f <= 2.0  # (a grid with steps of one sign and size, near enough)
            guess[0] = ends[i - 1, 0] + f * (ends[i - 1, 0] - ends[i - 2, 0])
            guess[1] = ends[i - 1, 1] + f * (ends[i - 1, 1] - ends[i - 2, 1])
        st, xe, _ = solve_frequency_sampled(prm, w_all[i], x, settings, 0, samples[i - k], unit, order,
                                            guess if extrapolate else none)
        out[i] = st
        ends[i, 0] = xe[0]
        ends[i, 1] = xe[1]
        if st[ST_STATUS] == STATUS_DIVERGED:
            x[0] = 1.0 + (1.0 + prm[ETA]) * prm[TP]
            x[1] = 0.0
        else:
            x[0] = xe[0]
            x[1] = xe[1]
    return out[k:], ends[k:], samples
