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
from hypoid.numerics.contact_shortcut import CO_NONE, CO_STATE, NCO, contact_orbit
from hypoid.numerics.period_table import frequency_table, steps_per_period, unit_table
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
    S_SHORTCUT,
    S_SS_TOL,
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
    return sweep_branch_after(prm, frequencies, x0, settings, np.empty(0), np.empty((0, NSTAT)), np.empty((0, 2)),
                              np.empty((0, NCO)))


@njit(cache=True, nogil=True)
def sweep_branch_after(prm, frequencies, x0, settings, prev_w, prev_stats, prev_ends, contact):
    """:func:`sweep_branch` continuing a branch after the points ``prev_w`` (frequencies, in sweep
    order; up to the last two are read) with their ``prev_stats`` rows and ``prev_ends`` states, as
    if one call had swept them all: a sweep in chunks (progress) gives the same result as one in
    a single call, since each point's first Newton solve is seeded from the two points before.
    ``x0`` is the start state (normally ``prev_ends[-1]``, or the static state after a diverged
    point).  ``contact``: the frequencies' drive-contact orbits (:func:`contact_orbits`, one row per
    frequency), or no rows to have each computed where wanted; the result is the same.  Returns
    the new points' ``(stats, end_states, samples)``."""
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
    unit = np.empty((0, NUNIT))  # the unit_table of the last step count integrated, shared while it holds
    guess = np.empty(2)
    none = np.empty(0)
    known = contact.shape[0] == n
    for i in range(k, k + n):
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
        st, xe, _, unit = solve_frequency_sampled(prm, w_all[i], x, settings, 0, samples[i - k], unit, order,
                                                  guess if extrapolate else none, contact[i - k] if known else none)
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


@njit(cache=True, nogil=True)
def orbit_cost(n_steps, previous):
    """A contact orbit's relative cost, to share a sweep's orbits out evenly: its steps, a fixed
    part per point, and the unit table when the step count differs from the previous point's
    (measured: a table row costs ~0.7 of an orbit's step, two rows per step)."""
    return n_steps + 64.0 + (1.4 * n_steps if n_steps != previous else 0.0)


@njit(cache=True, nogil=True)
def contact_orbits(prm, frequencies, settings, out, part, parts):
    """The drive-contact orbit (:func:`~hypoid.numerics.contact_shortcut.contact_orbit`) at each
    of part ``part`` of ``parts`` of the frequencies, into those rows of ``out`` (``(n, NCO)``):
    consecutive frequencies of about equal cost in all (the cost of an orbit goes with its step
    count, :func:`orbit_cost`), so threads can share one array, each its own rows and mostly its
    own step counts.

    An in-contact point's orbit does not depend on where the sweep comes from, only whether its
    transient provably reaches it does: a sweep up and down computes each frequency's orbit once
    here for both directions, and each branch applies the start-dependent test alone
    (:func:`~hypoid.numerics.contact_shortcut.contact_fixed_point_of`), with the same numbers as
    computing it per point.  Rows are marked not computed where the shortcut is off (or the
    method is not RK4).
    """
    n = frequencies.shape[0]
    total = 0.0
    last = -1
    for i in range(n):
        n_steps = steps_per_period(frequencies[i], settings[S_STEPS])
        total += orbit_cost(n_steps, last)
        last = n_steps
    on = settings[S_SHORTCUT] > 0.0 and settings[S_METHOD] == METHOD_RK4
    unit = np.empty((0, NUNIT))
    shift = (1.0 + prm[ETA]) * prm[TP]
    tol = settings[S_SS_TOL]
    done = 0.0
    last = -1
    for i in range(n):
        w = frequencies[i]
        n_steps = steps_per_period(w, settings[S_STEPS])
        cost = orbit_cost(n_steps, last)
        last = n_steps
        mid = done + 0.5 * cost  # the row belongs to the part its cost's midpoint falls in
        done += cost
        if not (part * total <= mid * parts < (part + 1) * total):
            continue
        out[i, CO_STATE] = CO_NONE
        if not on:
            continue
        if unit.shape[0] != 2 * n_steps + 1:
            unit = unit_table(prm, n_steps)
        h = 2.0 * np.pi / w / n_steps
        maps = np.empty((3, n_steps, 6))
        built = np.zeros(3, dtype=np.int64)
        contact_orbit(1, prm, w, h, frequency_table(w, unit), maps, built, shift, tol, out[i])
