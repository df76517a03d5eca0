"""Frequency sweeps with continuation, and steady time histories at one frequency."""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable, Sequence

import numpy as np

from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.model.params import check_range
from hypoid.numerics.branch_sweep import contact_orbits, sweep_branch, sweep_branch_after
from hypoid.numerics.contact_shortcut import NCO
from hypoid.numerics.solver_layout import NSTAT, STATUS_DIVERGED, STAT_NAMES, ST_STATUS, S_SAMPLES
from hypoid.numerics.period_table import NO_UNIT_TABLE
from hypoid.numerics.steady import solve_frequency, solve_frequency_sampled
from hypoid.numerics.equation import static_state
from hypoid.solve.results import (  # noqa: F401
    DIRECTIONS,
    MAX_SWEEP_POINTS,
    PROGRESS_CHUNK,
    PROGRESS_SECONDS,
    Simulation,
    SweepResult,
)
from hypoid.solve.settings import SolverSettings, resolve_settings


#: ``run_branch`` / ``sweep_branch_after`` arguments that hold nothing: no points before the
#: branch, no precomputed contact orbits.
NO_W, NO_STATS, NO_ENDS, NO_CONTACT = np.empty(0), np.empty((0, NSTAT)), np.empty((0, 2)), np.empty((0, NCO))


def frequency_grid(w_min: float = 0.1, w_max: float = 2.5, w_step: float = 0.01) -> np.ndarray:
    """Frequencies ``w_min, w_min + w_step, ..., w_max`` (w_max included; one point if equal)."""
    w_min = check_range("w_min", w_min, 1e-3, 100.0)
    w_max = check_range("w_max", w_max, 1e-3, 100.0)
    if w_max < w_min:
        raise ValidationError("w_max", f"{w_max} is below w_min = {w_min}")
    if w_max == w_min:
        return np.array([w_min])
    w_step = check_range("w_step", w_step, 1e-6, None)
    n = int(math.floor((w_max - w_min) / w_step + 1e-9)) + 1
    if n > MAX_SWEEP_POINTS:
        raise ValidationError("w_step", f"{n} frequencies requested; at most {MAX_SWEEP_POINTS}")
    grid = np.round(w_min + w_step * np.arange(n), 12)
    if w_max - grid[-1] > 1e-9 * max(1.0, w_max):
        grid = np.append(grid, w_max)
    return grid


def check_frequencies(frequencies) -> np.ndarray:
    try:
        w = np.asarray(frequencies, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValidationError("frequencies", "expected a sequence of numbers") from None
    if w.size == 0:
        raise ValidationError("frequencies", "empty frequency list")
    if w.size > MAX_SWEEP_POINTS:
        raise ValidationError("frequencies", f"{w.size} frequencies requested; at most {MAX_SWEEP_POINTS}")
    if not np.all(np.isfinite(w)):
        raise ValidationError("frequencies", "all frequencies must be finite")
    if np.any(w <= 0):
        raise ValidationError("frequencies", f"must be > 0, got {w[w <= 0][0]}")
    w = np.unique(w)
    return w


def _directions(direction: str) -> tuple[str, ...]:
    if direction == "both":
        return DIRECTIONS
    if direction in DIRECTIONS:
        return (direction,)
    raise ValidationError("direction", f"unknown direction {direction!r}; expected up, down or both")


def run_branch(prm: np.ndarray, frequencies: np.ndarray, x0: np.ndarray, settings_array: np.ndarray,
               progress: Callable[[int], None] | None = None,
               contact: np.ndarray = NO_CONTACT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kernel call for one branch, in chunks when progress is reported (same result; chunk sizes
    from :data:`~hypoid.solve.results.PROGRESS_SECONDS`):
    ``(stats, end states, stroboscopic samples)`` (see :func:`hypoid.numerics.branch_sweep.sweep_branch`);
    ``contact``: the frequencies' drive-contact orbits in branch order
    (:func:`hypoid.numerics.branch_sweep.contact_orbits`), or none."""
    known = contact.shape[0] == frequencies.size
    if progress is None:
        return sweep_branch_after(prm, frequencies, x0, settings_array, NO_W, NO_STATS, NO_ENDS, contact)
    stats = np.empty((frequencies.size, NSTAT))
    ends = np.empty((frequencies.size, 2))
    samples = np.empty((frequencies.size, int(settings_array[S_SAMPLES]), 2))
    x = np.asarray(x0, float).copy()
    lo, size, t0 = 0, PROGRESS_CHUNK, time.perf_counter()
    while lo < frequencies.size:
        hi = min(lo + size, frequencies.size)
        # the points before the chunk seed its first Newton solves as in one call (same result)
        s, e, smp = sweep_branch_after(prm, frequencies[lo:hi], x, settings_array, frequencies[max(0, lo - 2):lo],
                                       stats[max(0, lo - 2):lo], ends[max(0, lo - 2):lo],
                                       contact[lo:hi] if known else NO_CONTACT)
        stats[lo:hi], ends[lo:hi], samples[lo:hi] = s, e, smp
        last = s[-1]
        x = static_state(prm) if last[ST_STATUS] == STATUS_DIVERGED else e[-1].copy()
        progress(hi - lo)
        elapsed = time.perf_counter() - t0
        size = max(PROGRESS_CHUNK, int(PROGRESS_SECONDS * hi / elapsed) if elapsed > 0 else frequencies.size)
        lo = hi
    return stats, ends, samples


def _branch_order(frequencies: np.ndarray, direction: str) -> np.ndarray:
    return frequencies if direction == "up" else frequencies[::-1].copy()


def sweep(case: LoadCase, frequencies: Sequence[float] | None = None, direction: str = "both",
          method: str | None = None, settings: SolverSettings | None = None, *,
          x0: Sequence[float] | None = None, progress: Callable[[int], None] | None = None,
          parallel: bool = True, **overrides) -> SweepResult:
    """Sweep the mesh frequency up and/or down with continuation.

    Each frequency starts from the end state of the previous one (the first from the static
    deflection, or ``x0``), so coexisting stable responses appear as different up and down
    branches.  ``frequencies`` defaults to the paper's 0.1..2.5 in steps of 0.01; ``settings`` /
    keyword overrides set the solver (:class:`~hypoid.solve.settings.SolverSettings`;
    ``samples=K`` keeps K stroboscopic samples per point, the bifurcation diagram's data).
    Up and down run concurrently (the kernels release the GIL).
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    st = resolve_settings(settings, method, **overrides)
    w = frequency_grid() if frequencies is None else check_frequencies(frequencies)
    dirs = _directions(direction)
    prm = case.to_array()
    start = static_state(prm) if x0 is None else np.asarray(x0, dtype=float)
    if start.shape != (2,) or not np.all(np.isfinite(start)):
        raise ValidationError("x0", "expected a finite (p, p') pair")
    sa = st.to_array()
    both = len(dirs) > 1 and st.method == "rk4" and st.contact_shortcut
    # Both directions visit every frequency, and an in-contact point's orbit does not depend on
    # the direction: it is computed once (the frequencies shared between the threads), and each
    # branch tests it from its own start state (the same result as computing it per branch).
    contact = np.empty((w.size, NCO)) if both else NO_CONTACT
    jobs = {d: (prm, _branch_order(w, d), start, sa, progress) for d in dirs}
    if parallel and len(dirs) > 1:
        with ThreadPoolExecutor(max_workers=min(len(dirs), os.cpu_count() or 1)) as ex:
            if both:
                for f in [ex.submit(contact_orbits, prm, w, sa, contact, part, 2) for part in (0, 1)]:
                    f.result()
            futures = {d: ex.submit(run_branch, *args, contact=_branch_order(contact, d) if both else NO_CONTACT)
                       for d, args in jobs.items()}
            raw = {d: f.result() for d, f in futures.items()}
    else:
        if both:
            contact_orbits(prm, w, sa, contact, 0, 1)
        raw = {d: run_branch(*args, contact=_branch_order(contact, d) if both else NO_CONTACT)
               for d, args in jobs.items()}
    branches = {}
    for d, (stats, ends, samples) in raw.items():
        if d == "down":
            stats, ends, samples = stats[::-1], ends[::-1], samples[::-1]
        branches[d] = (stats, ends, samples)
    return SweepResult.from_arrays(case, st, w, branches)


def sweep_many(cases: Iterable[LoadCase], frequencies=None, direction: str = "both", method=None,
               settings=None, max_workers: int | None = None, **overrides) -> list[SweepResult]:
    """Independent sweeps of several cases, run concurrently on the local cores."""
    cases = list(cases)
    workers = max_workers or os.cpu_count() or 1
    with ThreadPoolExecutor(max_workers=workers) as ex:
        futs = [ex.submit(sweep, c, frequencies, direction, method, settings, parallel=False, **overrides)
                for c in cases]
        return [f.result() for f in futs]


def simulate(case: LoadCase, w: float, *, from_w: float | None = None, w_step: float = 0.01,
             periods: int = 8, x0: Sequence[float] | None = None, method: str | None = None,
             settings: SolverSettings | None = None, **overrides) -> Simulation:
    """Steady response at frequency ``w`` with its time history over ``periods`` mesh periods.

    ``from_w`` reaches the branch by continuation: the frequency is swept from ``from_w`` to
    ``w`` in steps of ``w_step`` first (the paper's Figure 9 sweeps down from 1.1 to 0.9).
    ``x0`` starts from a given state instead (e.g. a sweep point's ``end_p, end_v``).
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    w = check_range("w", w, 1e-3, 100.0)
    periods = int(check_range("periods", periods, 1, 10000))
    st = resolve_settings(settings, method, **overrides)
    prm = case.to_array()
    sa = st.to_array()
    x = static_state(prm) if x0 is None else np.asarray(x0, dtype=float)
    path = np.zeros(0)
    if from_w is not None:
        from_w = check_range("from_w", from_w, 1e-3, 100.0)
        w_step = check_range("w_step", w_step, 1e-6, 10.0)
        n = int(round(abs(w - from_w) / w_step))
        path = np.linspace(from_w, w, n + 1)[:-1] if n > 0 else np.zeros(0)
        if path.size:
            stats, ends, _ = sweep_branch(prm, path, x, sa)
            x = static_state(prm) if stats[-1, ST_STATUS] == STATUS_DIVERGED else ends[-1].copy()
    stats, xe, rec = solve_frequency(prm, w, x, sa, periods)
    sd = {name: float(v) for name, v in zip(STAT_NAMES, stats)}
    sd["end_p"], sd["end_v"] = float(xe[0]), float(xe[1])
    if rec.shape[0] == 0:
        raise ValidationError("w", f"the response at w = {w} diverged; no time history to show")
    n = rec.shape[0]
    t = np.linspace(0.0, periods * 2 * np.pi / w, n)
    return Simulation(case=case, w=w, t=t, p=rec[:, 0].copy(), dp=rec[:, 1].copy(), fd=rec[:, 2].copy(),
                      stats=sd, path=path)


def poincare_section(case: LoadCase, w: float, x0: Sequence[float] | None = None, points: int = 400,
                     settings: SolverSettings | None = None, **overrides) -> np.ndarray:
    """``(points, 2)`` stroboscopic states (p, p') of the steady response at ``w`` from ``x0``
    (default: the static deflection): the state at t = kT for ``points`` successive mesh periods
    after the transient (the engine's samples, :func:`hypoid.numerics.steady.solve_frequency_sampled`).
    A period-m orbit gives its m points (repeated); a response that does not settle within
    ``max_periods`` (raised to at least ``points``) a cloud."""
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    w = check_range("w", w, 1e-3, 100.0)
    points = int(check_range("points", points, 1, 4096))
    st = resolve_settings(settings, **overrides)
    st = st.copy(samples=points, max_periods=max(st.max_periods, points + st.min_periods))
    prm = case.to_array()
    x = static_state(prm) if x0 is None else np.asarray(x0, dtype=float)
    if x.shape != (2,) or not np.all(np.isfinite(x)):
        raise ValidationError("x0", "expected a finite (p, p') pair")
    out = np.empty((points, 2))
    solve_frequency_sampled(prm, w, x, st.to_array(), 0, out, NO_UNIT_TABLE, 1, np.empty(0), np.empty(0))
    return out
