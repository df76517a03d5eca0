"""The operating map: impact type, Fd STD / Fs and hysteresis over (load, mesh frequency).

One *row* of the map is one load's up and down sweep (:func:`hypoid.analysis.boundary_map.regime_cell`,
the task the studies run too).  :func:`map_dataset` is the one builder of the map's dataset:
``hypoid map --regime`` (:func:`regime_map`), :func:`operating_map` (the API, the notebook) and the
dashboard's "Operating map" tab all assemble their rows with it, so their netCDF files are the
same format.  Per cell it holds, on each branch (``direction`` up / down), the impact type, Fd
STD, Fd STD / Fs and the point's status, and over both branches the "worst of both" (the most
severe impact type, codes ordered N1 < N2 < N3 < S1 < S2 < D, and the larger STD / Fs) and the
hysteresis flag (up and down differ: the rule of :func:`hypoid.analysis.jumps.hysteresis_mask`).

Rows run wherever a *backend* says (any object with ``imap_unordered(fn, items)`` used as a
context manager, e.g. :func:`hypoid.studies.make_backend`'s local threads or a dask.distributed
client); without one they run on this machine's threads.  A ``rows`` mapping (row key -> row)
serves rows computed before and keeps the new ones, so refining a map or changing a parameter
that does not change a row reuses it.  The exact boundary curves of
:func:`hypoid.analysis.exact_boundary.boundary_curves` are attached on request
(:func:`attach_boundary`).
"""
from __future__ import annotations

import hashlib
import json
import math
from contextlib import nullcontext
from functools import partial
from typing import Callable, MutableMapping, Sequence

import numpy as np
import xarray as xr

from hypoid.analysis.boundary_map import _common_attrs, _frequencies, _grid, imap_local, regime_cell
from hypoid.analysis.exact_boundary import ParameterPath
from hypoid.analysis.jumps import hysteresis_mask
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.numerics.impact import ImpactType
from hypoid.solve.settings import SolverSettings, resolve_settings

#: Loads of the dashboard's progressive map: a coarse map first, then two refinements.
REFINEMENT_LOADS = (12, 24, 48)
#: The coarse map's frequencies: every 4th of the map's grid (cells 4 x wider).  A row's cost is
#: its points' transient periods, and on a grid 4 x coarser a point starts farther from its
#: neighbour's steady state, so a thin row costs about a third of a full one, not a quarter
#: (measured: 12 rows at 61 instead of 241 frequencies, 2.2 s instead of 5.9 s of CPU).
COARSE_STRIDE = 4
#: ... but never fewer than this many frequencies (a small grid is thinned less, or not at all).
COARSE_MIN_FREQUENCIES = 12
#: Most loads one map may have (each is a full up/down sweep).
MAX_LOADS = 2000
_IMPACT_ATTRS = {"long_name": "Tooth impact type code (N1 < N2 < N3 < S1 < S2 < D by severity)",
                 "flag_values": np.arange(7, dtype="int8"), "flag_meanings": " ".join(t.name for t in ImpactType)}


# -- the loads ------------------------------------------------------------------------------------
def refinement_levels(lo: float, hi: float, counts: Sequence[int] = REFINEMENT_LOADS) -> list[np.ndarray]:
    """Nested load grids over ``[lo, hi]``: each has ``counts[k]`` loads, both ends included, and
    is a subset of the next, so a refinement computes only the loads it adds (``12 + 12 + 24``
    rows for 12, 24, 48 loads, not 84).  The finest is evenly spaced; a coarser one takes the
    finer one's loads nearest to an even spacing."""
    counts = [int(n) for n in counts]
    if not counts or any(n < 2 for n in counts) or any(b <= a for a, b in zip(counts, counts[1:])):
        raise ValidationError("counts", f"expected increasing load counts >= 2, got {counts}")
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValidationError("loads", f"empty load range ({lo}, {hi})")
    finest = np.linspace(lo, hi, counts[-1])
    index = np.arange(counts[-1])
    levels = [index]
    for n in reversed(counts[:-1]):
        finer = levels[0]
        levels.insert(0, finer[np.round(np.linspace(0, finer.size - 1, n)).astype(int)])
    return [finest[i] for i in levels]


def thinned_grid(frequencies, stride: int = COARSE_STRIDE, min_count: int = COARSE_MIN_FREQUENCIES) -> np.ndarray:
    """Every ``stride``-th frequency of the sorted grid ``frequencies``, the last one always kept
    (the thin grid spans the same range); the stride is lowered until at least ``min_count``
    frequencies remain, down to 1 (the grid itself)."""
    w = np.asarray(frequencies, float)
    if int(stride) < 1 or int(min_count) < 2:
        raise ValidationError("stride", f"expected stride >= 1 and min_count >= 2, got {stride}, {min_count}")
    k = max(1, min(int(stride), (w.size - 1) // (int(min_count) - 1)))
    idx = np.arange(0, w.size, k)
    return w[idx] if idx[-1] == w.size - 1 else w[np.r_[idx, w.size - 1]]


def refinement_plan(lo: float, hi: float, frequencies, counts: Sequence[int] = REFINEMENT_LOADS,
                    stride: int = COARSE_STRIDE) -> list[tuple[np.ndarray, np.ndarray]]:
    """The progressive map's levels as ``(loads, frequencies)``: the loads of
    :func:`refinement_levels`; the coarsest level on the :func:`thinned_grid` of ``frequencies``
    (so it appears in about a third of the time), the refinements on ``frequencies`` itself.
    A thin row is not a full row (it continues from farther neighbours), so a refinement
    computes its every load on the full grid, the coarse level's loads included."""
    w = np.asarray(frequencies, float)
    levels = refinement_levels(lo, hi, counts)
    return [(loads, thinned_grid(w, stride) if k == 0 else w) for k, loads in enumerate(levels)]


def map_cases(case: LoadCase, loads, *, fixed_mesh: bool | None = None, table=None,
              extrapolate: bool = False) -> tuple[ParameterPath, list[LoadCase]]:
    """The row cases: ``case`` at each load, varied as the exact boundary varies Tp
    (:class:`~hypoid.analysis.exact_boundary.ParameterPath`: the table's load-dependent mesh for a
    case whose mesh is the table's at its load, else its own mesh held fixed)."""
    path = ParameterPath(case, "tp", fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
    tps = _grid("loads", loads)
    if tps.size > MAX_LOADS:
        raise ValidationError("loads", f"{tps.size} loads requested; at most {MAX_LOADS}")
    outside = [t for t in tps if not path.inside(float(t))]
    if outside:
        lo, hi = path.bounds
        raise ValidationError("loads", f"{outside[0]:g} is outside the load range [{lo:g}, {hi:g}]"
                                       + ("" if path.mode == "fixed" else " of the mesh table (extrapolate=True "
                                                                          "to go beyond)"))
    return path, [path.case_at(float(t)) for t in tps]


def row_key(case: LoadCase, frequencies: np.ndarray, settings: SolverSettings) -> str:
    """Identity of one row: equal keys give identical rows (the row cache's key)."""
    h = hashlib.sha256(case.to_array().tobytes())
    h.update(np.ascontiguousarray(frequencies, dtype=float).tobytes())
    h.update(json.dumps(settings.to_dict(), sort_keys=True).encode())
    return h.hexdigest()


# -- running the rows -----------------------------------------------------------------------------
def compute_rows(cases: Sequence[LoadCase], frequencies: np.ndarray, settings: SolverSettings, *, backend=None,
                 rows: MutableMapping | None = None, progress: Callable[[int, int], None] | None = None,
                 cancelled: Callable[[], bool] | None = None, workers: int | None = None) -> list[dict] | None:
    """The rows of ``cases`` in order: from ``rows`` where known, the rest on ``backend`` (None:
    local threads).  ``progress(done, total)`` after each row (cached ones count as done at
    once); ``cancelled()`` is asked after each row, and True stops the work (rows in flight on
    a cluster are cancelled) and returns None."""
    keys = [row_key(c, frequencies, settings) for c in cases]
    out: list = [None if rows is None else rows.get(k) for k in keys]
    todo = [i for i, r in enumerate(out) if r is None]
    total, done = len(cases), len(cases) - len(todo)
    if progress is not None:
        progress(done, total)
    if not todo:
        return out
    task = partial(regime_cell, frequencies=frequencies, settings=settings)
    items = [cases[i] for i in todo]
    with nullcontext() if backend is None else backend as be:
        results = imap_local(task, items, workers) if be is None else be.imap_unordered(task, items)
        try:
            for j, row in results:
                i = todo[j]
                out[i] = row
                if rows is not None:
                    rows[keys[i]] = row
                done += 1
                if progress is not None:
                    progress(done, total)
                if cancelled is not None and cancelled():
                    return None
        finally:
            results.close()  # stops what is still queued (the generators' own finally)
    return out


# -- the dataset ----------------------------------------------------------------------------------
def map_dataset(cells: Sequence[dict], frequencies: np.ndarray, settings: SolverSettings, zeta: float,
                kind: str = "regime") -> xr.Dataset:
    """The map's dataset from its rows (one :func:`regime_cell` result per load, any order):
    dimensions ``tp`` (the dimensionless load), ``direction`` (up, down) and ``frequency``."""
    cells = sorted(cells, key=lambda c: c["tp"])
    tps = np.array([c["tp"] for c in cells], float)
    dims = ("tp", "direction", "frequency")
    impact = np.stack([c["impact"] for c in cells]).astype("int8")
    std = np.stack([c["fd_std"] for c in cells]).astype(float)
    fs = np.array([c["fs"] for c in cells], float)
    ratio = std / fs[:, None, None]
    hyst = np.stack([hysteresis_mask(s[0], s[1], f) for s, f in zip(std, fs)]).astype("int8")
    ds = xr.Dataset(
        {
            "impact": (dims, impact, _IMPACT_ATTRS),
            "fd_std": (dims, std, {"long_name": "Fd STD"}),
            "status": (dims, np.stack([c["status"] for c in cells]).astype("int8"),
                       {"long_name": "0 ok, 1 not converged, 2 diverged"}),
            "fs": ("tp", fs, {"long_name": "Mean mesh force Fs = (1 + eta) Tp"}),
            "std_over_fs": (dims, ratio, {"long_name": "Fd STD / Fs (above 1: the paper's jump criterion)"}),
            "worst_impact": (("tp", "frequency"), impact.max(axis=1),
                             {**_IMPACT_ATTRS, "long_name": "Most severe impact type of the up and down branch"}),
            "worst_std_over_fs": (("tp", "frequency"), ratio.max(axis=1),
                                  {"long_name": "Larger Fd STD / Fs of the up and down branch"}),
            "hysteresis": (("tp", "frequency"), hyst,
                           {"long_name": "1 where the up and down branches differ (hysteresis)"}),
        },
        coords={"tp": ("tp", tps, {"long_name": "Dimensionless load Tp"}),
                "direction": ["up", "down"], "frequency": ("frequency", np.asarray(frequencies, float),
                                                           {"long_name": "Mesh frequency w = omega / omega_n"}),
                "zeta": float(zeta)},
    )
    ds.attrs.update(_common_attrs(kind, np.asarray(frequencies, float), settings))
    return ds


def regime_map(tp, zeta: float = 0.04, frequencies=None, settings: SolverSettings | None = None, *,
               runner=None, progress=None, max_workers: int | None = None, extrapolate: bool = False,
               table=None) -> xr.Dataset:
    """``hypoid map --regime``: the map of the table's cases at ``tp`` (load-dependent mesh) and
    ``zeta``.  ``runner`` as for :func:`hypoid.analysis.boundary_map.boundary_map`."""
    from hypoid.analysis.boundary_map import _cases, run_local

    tps = _grid("tp", tp)
    zeta = float(zeta)
    if not math.isfinite(zeta):
        raise ValidationError("zeta", "must be finite")
    w = _frequencies(frequencies)
    settings = resolve_settings(settings)
    cases = _cases(tps, np.array([zeta]), extrapolate, table)
    cells = (runner or run_local)(cases, partial(regime_cell, frequencies=w, settings=settings),
                                  progress=progress, max_workers=max_workers)
    return map_dataset(cells, w, settings, zeta)


def operating_map(case: LoadCase | None = None, loads=None, frequencies=None, settings: SolverSettings | None = None,
                  *, n_loads: int = REFINEMENT_LOADS[0], fixed_mesh: bool | None = None, table=None,
                  extrapolate: bool = False, backend=None, workers: int | None = None,
                  rows: MutableMapping | None = None, progress: Callable[[int, int], None] | None = None,
                  cancelled: Callable[[], bool] | None = None, boundary=False,
                  boundary_options: dict | None = None) -> xr.Dataset | None:
    """The operating map of ``case`` (default: Table 2 at Tp 2.01, zeta 0.04) over ``loads``
    (default: ``n_loads`` evenly over the mesh table's load range) and ``frequencies`` (default
    0.1..2.5 step 0.01), at the case's damping.

    The load varies as for the exact boundary (:func:`map_cases`).  ``backend``: where the rows
    run (e.g. ``hypoid.studies.make_backend("dask", scheduler="tcp://host:8786")``; None: local
    threads).  ``rows``, ``progress``, ``cancelled``: see :func:`compute_rows` (a cancelled map
    returns None; ``cancelled`` also stops the boundary curves at their next continuation step).
    ``boundary``: True to compute and attach the exact boundary curves (:func:`boundary_curves`,
    ``boundary_options`` passed on), or a :class:`~hypoid.analysis.exact_boundary.BoundaryCurves`
    to attach.  The case's own load is
    the attribute ``case_tp`` (the dashboard's load line).
    """
    case = LoadCase.from_table(2.01, zeta=0.04) if case is None else case
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    if loads is None:
        path = ParameterPath(case, "tp", fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
        if not (isinstance(n_loads, (int, np.integer)) and n_loads >= 2):
            raise ValidationError("n_loads", f"expected an integer >= 2, got {n_loads!r}")
        loads = np.linspace(*path.table.tp_range, int(n_loads))
    path, cases = map_cases(case, loads, fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
    w = _frequencies(frequencies)
    settings = resolve_settings(settings)
    cells = compute_rows(cases, w, settings, backend=backend, rows=rows, progress=progress,
                         cancelled=cancelled, workers=workers)
    if cells is None:
        return None
    ds = map_dataset(cells, w, settings, case.zeta, kind="operating")
    ds.attrs.update(case_tp=float(case.tp), mesh=path.mode, case_json=json.dumps(case.to_dict()),
                    mesh_table=path.table.describe())
    if boundary is not False and boundary is not None:
        if boundary is True:
            from hypoid.analysis.exact_boundary import boundary_curves

            opts = {"period_doubling": False, "settings": settings, **(boundary_options or {})}
            boundary = boundary_curves(case, float(w[0]), float(w[-1]), "tp", fixed_mesh=fixed_mesh, table=table,
                                       extrapolate=extrapolate, cancelled=cancelled, **opts)
            if boundary is None:  # cancelled while the curves were computed
                return None
        ds = attach_boundary(ds, boundary)
    return ds


def zeta_series(case: LoadCase, w_min: float = 0.1, w_max: float = 2.5) -> dict | None:
    """Tp*(zeta) and Tp_g(zeta) for the (zeta, Tp) plane: the shipped series of the paper's
    Table 2 (:func:`hypoid.analysis.exact_boundary.shipped_series`) when ``case`` has that mesh
    and the range is the series' 0.1..2.5; None otherwise (computing it takes minutes)."""
    from hypoid.analysis.exact_boundary import shipped_series
    from hypoid.analysis.exact_boundary.parameter import mesh_matches_table
    from hypoid.model.tables import default_table

    if (w_min, w_max) != (0.1, 2.5) or not mesh_matches_table(case, default_table()):
        return None
    return shipped_series()


def attach_boundary(ds: xr.Dataset, curves) -> xr.Dataset:
    """``ds`` with the exact boundary curves of a :class:`BoundaryCurves` (in Tp): every curve point
    along ``boundary_point`` (``boundary_curve`` index, ``boundary_kind``, ``boundary_label``,
    ``boundary_w``, ``boundary_tp``), the cusps along ``cusp`` and, as attributes, the critical
    load Tp* (``critical_load``, the largest observable cusp) and the grazing load
    (``grazing_load``) with their frequencies."""
    if curves.parameter != "tp":
        raise ValidationError("boundary", f"the operating map overlays curves in Tp, got {curves.parameter!r}")
    b = curves.to_dataset()
    out = ds.drop_vars([v for v in ds.data_vars if str(v).startswith(("boundary_", "cusp_"))])
    out = out.assign(
        boundary_curve=("boundary_point", b["curve"].values), boundary_kind=("boundary_point", b["kind"].values),
        boundary_label=("boundary_point", b["label"].values), boundary_w=("boundary_point", b["w"].values),
        boundary_tp=("boundary_point", b["value"].values), cusp_w=("cusp", b["cusp_w"].values),
        cusp_tp=("cusp", b["cusp_value"].values), cusp_observable=("cusp", b["cusp_observable"].values))
    out["boundary_kind"].attrs["long_name"] = "Curve kind: grazing (linear -> impacting), fold (jump edge)"
    out.attrs.update(critical_load=float(curves.critical), critical_w=float(curves.critical_w),
                     grazing_load=float(curves.grazing_value), grazing_w=float(curves.grazing_w),
                     boundary_mode=curves.mode, boundary_notes="; ".join(curves.notes))
    return out


def boundary_of(ds: xr.Dataset) -> dict | None:
    """The curves attached by :func:`attach_boundary` as plain arrays (None if there are none):
    ``curves`` = [(kind, label, w, tp), ...], ``cusps`` = (w, tp, observable), ``critical_load``,
    ``grazing_load``."""
    if "boundary_w" not in ds:
        return None
    idx = ds["boundary_curve"].values
    curves = []
    for i in np.unique(idx):
        sel = idx == i
        curves.append((str(ds["boundary_kind"].values[sel][0]), [str(x) for x in ds["boundary_label"].values[sel]],
                       ds["boundary_w"].values[sel], ds["boundary_tp"].values[sel]))
    return {"curves": curves, "cusps": (ds["cusp_w"].values, ds["cusp_tp"].values,
                                        ds["cusp_observable"].values.astype(bool)),
            "critical_load": float(ds.attrs.get("critical_load", math.nan)),
            "critical_w": float(ds.attrs.get("critical_w", math.nan)),
            "grazing_load": float(ds.attrs.get("grazing_load", math.nan))}


__all__ = ["COARSE_STRIDE", "REFINEMENT_LOADS", "attach_boundary", "boundary_of", "compute_rows", "map_cases",
           "map_dataset", "operating_map", "refinement_levels", "refinement_plan", "regime_map", "row_key",
           "thinned_grid", "zeta_series"]
