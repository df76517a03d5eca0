"""Basins of attraction at one (case, w): which response each initial state (p0, p0') reaches.

The candidate attractors are the stable periodic orbits at ``w``: those the continuation finds
(:func:`hypoid.analysis.continuation.compute_branches` over a window around ``w``, so coexisting
responses that no sweep reaches are included) and the sweeps' own steady states there, each
polished by shooting at exactly ``w`` and kept once.  A grid of start states at phase 0 is then
iterated with the engine's period map, a cell (a block of grid rows) at a time, on the local
cores or any runner of :mod:`hypoid.studies.backends` (dask), by
:func:`hypoid.numerics.attraction.settle_states`.  States that reach none of them within
``max_periods`` are "other" (a non-periodic attractor, or one of a period above ``max_period``).

Quick use::

    ds = hypoid.basins(hypoid.LoadCase.from_table(0.99), 1.84, grid=200)
    ds["basin"].plot()                # index into ds.attractor; -1 other, -2 diverged
    ds["fraction"].values             # share of the grid per attractor
"""
from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np
import xarray as xr

from hypoid._version import __version__
from hypoid.analysis.continuation import compute_branches
from hypoid.analysis.orbits import ShootingError, make_orbit, newton_fixed_point, param_array, steps_of
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.model.params import check_range
from hypoid.numerics.attraction import DIVERGED, OTHER, START_RADIUS, capture_region, settle_states
from hypoid.numerics.floquet import iterate_map
from hypoid.numerics.period_table import steps_per_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.solve.settings import resolve_settings

#: Smallest capture radius (relative to the point's size) around an attractor's stroboscopic
#: points: the radius used where the checked ellipse (:func:`capture_region`) is not larger.
CAPTURE = 1e-3
#: Two orbits are one attractor when one's phase point is within this (relative) of the other's.
SAME_ORBIT = 1e-6
#: Grid rows per cell (the unit of work handed to a runner).
ROWS_PER_CELL = 8
LABEL_NAMES = {OTHER: "other", DIVERGED: "diverged"}


@dataclass
class Attractor:
    """A stable periodic orbit at the basin's frequency: its m stroboscopic points (phase 0)."""

    n_periods: int
    points: np.ndarray
    fd_std: float
    impact: str
    mu_max: float
    source: str

    def same_as(self, other: "Attractor") -> bool:
        if other.n_periods != self.n_periods:
            return False
        x = self.points[0]
        tol = SAME_ORBIT * (1.0 + np.max(np.abs(x)))
        return any(np.max(np.abs(x - y)) <= tol for y in other.points)


def orbit_points(prm, w, x, n, n_min) -> np.ndarray:
    """The n stroboscopic points of the orbit through ``x`` (``x`` first)."""
    pts = [np.asarray(x, float)]
    for _ in range(n - 1):
        pts.append(iterate_map(pts[-1].copy(), prm, w, steps_per_period(w, n_min), 1, RK4_A, RK4_B, RK4_C)[0])
    return np.array(pts)


def polish(prm, w, x0, n, n_min, source) -> Attractor | None:
    """A stable orbit of period n at ``w`` by Newton from ``x0``, or None."""
    try:
        x, J, hist = newton_fixed_point(prm, w, x0, n, n_min)
    except ShootingError:
        return None
    orbit = make_orbit(prm, w, x, n, n_min, J, hist)
    if not orbit.stable:
        return None
    mu = float(np.max(np.abs(orbit.multipliers)))
    return Attractor(n, orbit_points(prm, w, x, n, n_min), float(orbit.fd_std), orbit.impact.name, mu, source)


def stable_guesses(bs, w: float) -> list[tuple[int, np.ndarray]]:
    """``(period, state)`` per stable stretch of a branch of ``bs`` that brackets ``w`` (its two
    stable orbits interpolated linearly to ``w``): the coexisting stable responses the
    continuation found there (before polishing at ``w``)."""
    out = []
    for b in bs.branches:
        for o0, o1 in zip(b.points, b.points[1:]):
            lo, hi = sorted((o0.w, o1.w))
            if lo <= w <= hi and o0.stable and o1.stable:
                lam = 0.5 if hi == lo else (w - o0.w) / (o1.w - o0.w)
                out.append((b.n_periods, o0.x + lam * (o1.x - o0.x)))
    return out


def find_attractors(case: LoadCase, w: float, *, settings=None, window: float = 0.2,
                    max_period: int = 2, branches=None) -> list[Attractor]:
    """Stable periodic orbits at ``w``: continuation over ``[w - window, w + window]`` (its
    stable orbits bracketing ``w`` are interpolated and polished at ``w``) and the sweeps'
    steady states at ``w``; each kept once, largest Fd STD first.  ``branches``: a
    :class:`~hypoid.analysis.continuation.BranchSet` of the case already computed over a range
    containing ``w`` (the dashboard's orbit overlay), used instead of a new continuation."""
    s = resolve_settings(settings)
    n_min = steps_of(s)
    prm = param_array(case)
    bs = branches if branches is not None else compute_branches(
        case, max(w - window, 0.05), w + window, settings=s, max_period=max_period)
    found: list[Attractor] = []

    def add(att):
        if att is None:
            return
        for a in found:
            if att.same_as(a):
                if att.source not in a.source:
                    a.source = f"{a.source}, {att.source}"
                return
        found.append(att)

    for n, x in stable_guesses(bs, w):
        add(polish(prm, w, x, n, n_min, "continuation"))
    ds = bs.sweep.dataset
    i = int(np.argmin(np.abs(ds["frequency"].values - w)))
    for d in bs.sweep.directions:
        sel = ds.sel(direction=d)
        n = int(sel.period.values[i])
        if int(sel.converged.values[i]) and 1 <= n <= max_period:
            x = np.array([float(sel.end_p.values[i]), float(sel.end_v.values[i])])
            add(polish(prm, w, x, n, n_min, f"sweep {d}"))
    return sorted(found, key=lambda a: -a.fd_std)


def default_ranges(attractors: list[Attractor], margin: float = 0.5):
    """p0 and p0' ranges around every attractor point, widened by ``margin`` of their span (at
    least one half-backlash either way)."""
    pts = np.concatenate([a.points for a in attractors]) if attractors else np.zeros((1, 2))
    out = []
    for j in range(2):
        lo, hi = float(pts[:, j].min()), float(pts[:, j].max())
        pad = max(margin * (hi - lo), 1.0)
        out.append((lo - pad, hi + pad))
    return tuple(out)


def _range(name, value):
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValidationError(name, f"expected a (low, high) pair, got {value!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValidationError(name, f"expected finite low < high, got ({lo}, {hi})")
    return lo, hi


def local_runner(max_workers=None):
    """Threads on this machine: the kernel releases the GIL.  A ``progress`` callback that raises
    (a cancelled request) cancels the cells not yet started."""

    def runner(items, task, progress=None, max_workers_=None):
        workers = max_workers or max_workers_ or os.cpu_count() or 1
        with ThreadPoolExecutor(max_workers=workers) as ex:
            futures = [ex.submit(task, item) for item in items]
            out = []
            try:
                for f in futures:
                    out.append(f.result())
                    if progress is not None:
                        progress(1)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        return out

    return runner


@dataclass
class BasinCell:
    """One block of grid rows: the picklable unit of work for a runner (dask ships it)."""

    prm: np.ndarray
    w: float
    n_min: int
    starts: np.ndarray
    att_points: np.ndarray
    att_sizes: np.ndarray
    att_metric: np.ndarray
    att_radius: np.ndarray
    max_periods: int


def settle_cell(cell: BasinCell):
    labels = np.empty(cell.starts.shape[0], dtype=np.int64)
    periods = np.empty(cell.starts.shape[0], dtype=np.int64)
    settle_states(cell.prm, cell.w, cell.n_min, cell.starts, cell.att_points, cell.att_sizes,
                  cell.att_metric, cell.att_radius, cell.max_periods, labels, periods)
    return labels, periods


def capture_regions(prm, w, n_min, atts: list[Attractor], capture: float, early: bool = True):
    """Per attractor the checked capture ellipses (:func:`capture_region`): ``(metric, radius)``
    arrays of shape ``(n_att, m_max, 3)`` and ``(n_att, m_max)``; ``early=False``: the radius is
    the plain tolerance ``capture (1 + max|x*|)`` alone."""
    m_max = max([a.n_periods for a in atts], default=1)
    metric = np.zeros((len(atts), m_max, 3))
    radius = np.zeros((len(atts), m_max))
    for k, a in enumerate(atts):
        others = [b.points for i, b in enumerate(atts) if i != k]
        floor = capture * (1.0 + float(np.max(np.abs(a.points))))
        met, rad = capture_region(prm, w, n_min, a.points, a.n_periods, floor,
                                  np.concatenate(others) if others else None,
                                  START_RADIUS if early else 0.0)
        metric[k, :a.n_periods] = met
        radius[k, :a.n_periods] = rad
    return metric, radius


def basins(case: LoadCase, w: float, *, grid: int | tuple = 200, p_range=None, v_range=None,
           attractors: list[Attractor] | None = None, max_periods: int = 2000, capture: float = CAPTURE,
           settings=None, runner=None, progress=None, window: float = 0.2, max_period: int = 2,
           early_capture: bool = True) -> xr.Dataset:
    """The basins of attraction of the stable responses at mesh frequency ``w``.

    ``grid`` start states per axis (or ``(n_p, n_v)``) over ``p_range`` x ``v_range`` (default:
    around all attractors, :func:`default_ranges`), at phase 0 of the mesh period.  Returns an
    :class:`xarray.Dataset` with ``basin`` (``(p0, v0)``: index into the ``attractor``
    dimension, -1 other, -2 diverged), ``periods`` (periods integrated per start), per attractor
    its stroboscopic points, period, Fd STD, impact, largest multiplier, source and ``fraction``
    of the grid, and ``fraction_other`` / ``fraction_diverged``.  ``runner``: a runner of
    :func:`hypoid.studies.backends.make_runner` (default: local threads).  A start is
    captured inside the checked ellipse around an attractor point
    (:func:`hypoid.numerics.attraction.capture_region`); ``early_capture=False`` waits until it is
    within the plain tolerance ``capture`` (slower, for comparison).
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    w = check_range("w", w, 1e-3, 100.0)
    n_p, n_v = (grid, grid) if np.isscalar(grid) else tuple(grid)
    for name, n in (("grid", n_p), ("grid", n_v)):
        if isinstance(n, bool) or int(n) != n or not 2 <= int(n) <= 4000:
            raise ValidationError(name, f"expected an integer 2..4000 per axis, got {n!r}")
    n_p, n_v = int(n_p), int(n_v)
    max_periods = int(check_range("max_periods", max_periods, 1, 1e6))
    capture = check_range("capture", capture, 1e-12, 0.1)
    s = resolve_settings(settings)
    n_min = steps_of(s)
    prm = param_array(case)
    atts = list(attractors) if attractors is not None else find_attractors(
        case, w, settings=s, window=window, max_period=max_period)
    dp, dv = default_ranges(atts)
    p_lo, p_hi = _range("p_range", p_range if p_range is not None else dp)
    v_lo, v_hi = _range("v_range", v_range if v_range is not None else dv)
    p0 = np.linspace(p_lo, p_hi, n_p)
    v0 = np.linspace(v_lo, v_hi, n_v)
    m_max = max([a.n_periods for a in atts], default=1)
    att_points = np.zeros((len(atts), m_max, 2))
    for k, a in enumerate(atts):
        att_points[k, :a.n_periods] = a.points
    att_sizes = np.array([a.n_periods for a in atts], dtype=np.int64)
    att_metric, att_radius = capture_regions(prm, w, n_min, atts, capture, early=bool(early_capture))
    P, V = np.meshgrid(p0, v0, indexing="ij")
    starts = np.stack([P.ravel(), V.ravel()], axis=1)
    rows = ROWS_PER_CELL * n_v
    cells = [BasinCell(prm, w, n_min, starts[i:i + rows].copy(), att_points, att_sizes, att_metric,
                       att_radius, max_periods) for i in range(0, starts.shape[0], rows)]
    run = runner if runner is not None else local_runner()
    results = run(cells, settle_cell, progress=progress)
    labels = np.concatenate([r[0] for r in results]).reshape(n_p, n_v)
    periods = np.concatenate([r[1] for r in results]).reshape(n_p, n_v)
    return basin_dataset(case, w, p0, v0, labels, periods, atts, s, max_periods, capture, att_radius)


def basin_dataset(case, w, p0, v0, labels, periods, atts, settings, max_periods, capture,
                  capture_radius) -> xr.Dataset:
    n = labels.size
    m_max = max([a.n_periods for a in atts], default=1)
    pts = np.full((len(atts), m_max, 2), np.nan)
    for k, a in enumerate(atts):
        pts[k, :a.n_periods] = a.points
    ds = xr.Dataset(
        {
            "basin": (("p0", "v0"), labels.astype("int8")),
            "periods": (("p0", "v0"), periods.astype("int32")),
            "attractor_p": (("attractor", "point"), pts[:, :, 0]),
            "attractor_v": (("attractor", "point"), pts[:, :, 1]),
            "n_periods": ("attractor", np.array([a.n_periods for a in atts], dtype="int16")),
            "fd_std": ("attractor", np.array([a.fd_std for a in atts], float)),
            "impact": ("attractor", np.array([a.impact for a in atts], dtype=str)),
            "mu_max": ("attractor", np.array([a.mu_max for a in atts], float)),
            "source": ("attractor", np.array([a.source for a in atts], dtype=str)),
            "capture_radius": (("attractor", "point"), np.where(np.isnan(pts[:, :, 0]), np.nan, capture_radius)),
            "fraction": ("attractor", np.array([(labels == k).sum() / n for k in range(len(atts))], float)),
        },
        coords={"p0": p0, "v0": v0, "attractor": np.arange(len(atts)), "point": np.arange(m_max)},
    )
    ds["basin"].attrs.update(long_name="Attractor reached from (p0, p0') at phase 0",
                                 flag_values=np.array([DIVERGED, OTHER], dtype="int8"),
                                 flag_meanings="diverged other (others: index of the attractor)")
    ds["p0"].attrs.update(long_name="Initial relative displacement p(0)", units="half backlash b")
    ds["v0"].attrs.update(long_name="Initial relative velocity p'(0)", units="–")
    ds["periods"].attrs.update(long_name="Mesh periods integrated before the state was captured",
                               units="mesh cycles")
    ds["capture_radius"].attrs.update(
        long_name="Radius of the checked capture ellipses (Lyapunov form of the period map)",
        units="half backlash b")
    ds["fraction"].attrs.update(long_name="Share of the grid in the basin of each attractor", units="1")
    ds.attrs.update(
        title="hypoid basins of attraction", hypoid_version=__version__,
        created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        case_json=json.dumps(case.to_dict()), settings_json=json.dumps(settings.to_dict()),
        w=float(w), tp=case.tp, zeta=case.zeta, max_periods=int(max_periods), capture=float(capture),
        fraction_other=float((labels == OTHER).sum() / n),
        fraction_diverged=float((labels == DIVERGED).sum() / n),
    )
    return ds
