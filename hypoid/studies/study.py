"""Parameter studies: grids over any case parameters and Monte Carlo scatter around a case.

A :class:`Study` is a list of *cells*, each one load case (built from a base case and a few
parameter values) swept up and down:

* a **grid** takes the Cartesian product of value lists, e.g. ``{"tp": [...], "k_a1": [...]}``;
  the result has one dimension per grid parameter;
* a **sample** study draws ``n`` cases around the base case (``normal`` or ``uniform`` scatter
  per parameter, absolute or relative, from a seeded generator); the result has a ``sample``
  dimension and, for the ``jumps`` task, the distributions of max STD / Fs and of jump counts.

Parameters are ``tp`` (the mesh follows Table 2, interpolated), ``zeta``, ``eta``,
``coast_ratio`` and the harmonics ``<q>_a<n>`` / ``<q>_phi<n>`` for ``q`` in ``lambda_p``,
``lambda_g``, ``k``, ``e`` (amplitude / phase of harmonic ``n``, from 1).

The per-cell work is :func:`hypoid.analysis.boundary_map.boundary_cell` (task ``jumps``: jump counts,
max STD / Fs, located jumps) or :func:`hypoid.analysis.boundary_map.regime_cell` (task ``sweep``: Fd STD and
impact type per branch point), so a study over (tp, zeta) is the same computation as
``boundary_map``.  :func:`run_study` sends batches of cells to a backend
(:mod:`hypoid.studies.backends`), saves each cell the moment it arrives in a :class:`~hypoid.studies.store.CellStore`
(so an interrupted study loses nothing that finished and resumes where it stopped) and
consolidates the cells into one :class:`xarray.Dataset`.  The engine is deterministic, so the
result does not depend on the backend, the batching or the order in which cells finish.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import numbers
import re
from contextlib import closing
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import partial
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from hypoid._version import __version__
from hypoid.analysis import boundary_map as boundary
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError, finite_values
from hypoid.model.mesh import MAX_HARMONICS
from hypoid.numerics.impact import ImpactType
from hypoid.solve.settings import SolverSettings
from hypoid.solve.sweep import frequency_grid
from hypoid.studies.backends import make_backend
from hypoid.studies.store import CellStore

TASKS = ("jumps", "sweep")
SCALAR_PARAMS = ("tp", "zeta", "eta", "coast_ratio")
_HARMONIC = re.compile(r"^(lambda_p|lambda_g|k|e)_(a|phi)([1-9]\d*)$")
MAX_CELLS = boundary.MAX_CELLS
MAX_BATCH = 1000
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
#: Scalar outputs of the jumps task and their stored dtypes (as in ``boundary_map``).
JUMP_FIELDS = {"n_jumps": "int16", "n_jumps_up": "int16", "n_jumps_down": "int16", "max_std": "float64",
               "fs": "float64", "max_std_over_fs": "float64", "criterion_jump": "int8", "contact_loss": "int8",
               "criterion_agrees": "int8", "n_hysteresis": "int16", "worst_impact": "int8",
               "not_converged": "int16"}
#: Per-jump outputs (padded to the largest count with the fill value).
JUMP_SLOTS = {"jump_w": ("float64", np.nan), "jump_branch": ("int8", -1), "jump_kind": ("int8", -1)}
SWEEP_FIELDS = {"impact": "int8", "fd_std": "float64", "status": "int8"}


# -- parameters -----------------------------------------------------------------------------------
def check_parameter(name: str, where: str) -> str:
    """``name`` if it is a study parameter, else a ValidationError naming ``where``."""
    if name in SCALAR_PARAMS:
        return name
    m = _HARMONIC.match(str(name))
    if m and int(m.group(3)) <= MAX_HARMONICS:
        return name
    raise ValidationError(where, f"unknown parameter {name!r}; expected one of {', '.join(SCALAR_PARAMS)} or "
                                 "<q>_a<n> / <q>_phi<n> with q in lambda_p, lambda_g, k, e and n >= 1")


def build_case(values: dict, base: dict, extrapolate: bool = False, table=None) -> LoadCase:
    """The case of one cell: ``base`` (``tp``, ``zeta``, other parameters, ``damping``) updated by
    ``values``.  The mesh is ``table``'s (a :class:`~hypoid.model.tables.MeshTable`, default the paper's
    Table 2) at the cell's ``tp``; other parameters override it."""
    p = {**base, **values}
    extra = {k: p[k] for k in ("damping", "coast_ratio") if k in p}
    case = LoadCase.from_table(float(p["tp"]), zeta=float(p.get("zeta", 0.04)), extrapolate=extrapolate,
                               table=table, **extra)
    over: dict = {}
    if "eta" in p:
        over["eta"] = float(p["eta"])
    for name, v in p.items():
        m = _HARMONIC.match(name)
        if not m:
            continue
        q, what, n = m.group(1), m.group(2), int(m.group(3))
        amps, phs = over.get(q, (list(getattr(case.mesh, q).amplitudes), list(getattr(case.mesh, q).phases)))
        while len(amps) < n:  # a higher harmonic than the table has: start from zero
            amps.append(0.0)
            phs.append(0.0)
        (amps if what == "a" else phs)[n - 1] = float(v)
        over[q] = (amps, phs)
    return case.copy(**over) if over else case


def nominal_value(case: LoadCase, name: str) -> float:
    """The value of parameter ``name`` in ``case`` (0 for a harmonic the case does not have)."""
    if name in ("tp", "zeta", "coast_ratio"):
        return float(getattr(case, name))
    if name == "eta":
        return float(case.mesh.eta)
    q, what, n = _HARMONIC.match(name).groups()
    s = getattr(case.mesh, q)
    seq = s.amplitudes if what == "a" else s.phases
    return float(seq[int(n) - 1]) if int(n) <= len(seq) else 0.0


# -- the study ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scatter:
    """Random scatter of one parameter: ``normal`` (``size`` = standard deviation) or
    ``uniform`` (``size`` = half width), absolute or ``relative`` to the nominal value."""

    dist: str
    size: float
    relative: bool = False

    def __post_init__(self):
        if self.dist not in ("normal", "uniform"):
            raise ValidationError("dist", f"expected normal or uniform, got {self.dist!r}")
        if not (isinstance(self.size, numbers.Real) and math.isfinite(self.size) and self.size > 0):
            raise ValidationError("sd" if self.dist == "normal" else "half_width", f"must be > 0, got {self.size!r}")

    def draw(self, rng: np.random.Generator, nominal: float, n: int) -> np.ndarray:
        z = rng.standard_normal(n) if self.dist == "normal" else rng.uniform(-1.0, 1.0, n)
        return nominal * (1.0 + self.size * z) if self.relative else nominal + self.size * z


@dataclass(frozen=True, eq=False)  # eq=False: arrays inside; identity is fingerprint()
class Study:
    """A parameter study: a base case, what to vary, the frequencies and the solver.

    Build one with :meth:`grid`, :meth:`samples` or :func:`hypoid.studies.config.study_from_config`.
    ``cells()`` lists the per-cell parameter values (grid: C order over the grid axes).
    """

    base: dict
    frequencies: np.ndarray
    settings: SolverSettings
    task: str = "jumps"
    grid_axes: dict = field(default_factory=dict)
    scatter: dict = field(default_factory=dict)
    n_samples: int = 0
    seed: int = 0
    refine: bool = True
    tol: float = 1e-3
    batch: int = 1
    extrapolate: bool = False
    #: Mesh parameters against load (:class:`~hypoid.model.tables.MeshTable`); None: the paper's Table 2
    table: object = None

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def grid(cls, axes: dict, base: dict | None = None, frequencies=None, settings: SolverSettings | None = None,
             **kw) -> "Study":
        """A grid study over ``axes`` (``{name: values}``, Cartesian product in the given order)."""
        if not axes:
            raise ValidationError("grid", "give at least one parameter to vary")
        clean = {}
        for name, values in axes.items():
            check_parameter(name, f"grid.{name}")
            clean[name] = finite_values(values, f"grid.{name}", distinct=True)
        n = math.prod(a.size for a in clean.values())
        if n > MAX_CELLS:
            raise ValidationError("grid", f"{n} cells requested; at most {MAX_CELLS}")
        study = cls._make(base, frequencies, settings, grid_axes=clean, **kw)
        # Every value on its own with the base case, now (cheap: sum, not product, of the axis
        # lengths).  Combinations are checked when the cells are packed, before anything runs.
        for name, a in clean.items():
            for j, v in enumerate(a):
                try:
                    study.case({name: float(v)})
                except ValidationError as err:
                    raise ValidationError(f"grid.{name}[{j}]: {err.field}", str(err).split(": ", 1)[1]) from None
        return study

    @classmethod
    def samples(cls, n: int, scatter: dict, base: dict | None = None, seed: int = 0, frequencies=None,
                settings: SolverSettings | None = None, **kw) -> "Study":
        """``n`` random cases around ``base``: ``scatter`` maps a parameter to a :class:`Scatter`."""
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n <= MAX_CELLS:
            raise ValidationError("samples.n", f"expected an integer in 1..{MAX_CELLS}, got {n!r}")
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValidationError("samples.seed", f"expected a non-negative integer, got {seed!r}")
        if not scatter:
            raise ValidationError("samples.scatter", "give at least one parameter to scatter")
        for name, sc in scatter.items():
            check_parameter(name, f"samples.scatter.{name}")
            if not isinstance(sc, Scatter):
                raise ValidationError(f"samples.scatter.{name}", "expected a Scatter")
        study = cls._make(base, frequencies, settings, scatter=dict(scatter), n_samples=int(n), seed=int(seed), **kw)
        study.cells()  # draw now: an impossible sample (e.g. k amplitudes >= 1) fails here, not on a worker
        return study

    @classmethod
    def _make(cls, base, frequencies, settings, **kw) -> "Study":
        base = dict(base or {})
        base.setdefault("tp", 2.01)
        base.setdefault("zeta", 0.04)
        for name in base:
            if name != "damping":
                check_parameter(name, f"case.{name}")
        w = frequency_grid() if frequencies is None else finite_values(frequencies, "frequencies")
        if w.size == 0 or np.any(w <= 0) or np.any(np.diff(w) <= 0):
            raise ValidationError("frequencies", "expected increasing positive frequencies")
        task = kw.get("task", "jumps")
        if task not in TASKS:
            raise ValidationError("task", f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
        batch = kw.get("batch", 1)
        if isinstance(batch, bool) or not isinstance(batch, numbers.Integral) or not 1 <= batch <= MAX_BATCH:
            raise ValidationError("run.batch", f"expected an integer in 1..{MAX_BATCH}, got {batch!r}")
        tol = kw.get("tol", 1e-3)
        if not (isinstance(tol, numbers.Real) and math.isfinite(tol) and tol > 0):
            raise ValidationError("jumps.tol", f"must be > 0, got {tol!r}")
        study = cls(base=base, frequencies=w, settings=settings if settings is not None else SolverSettings(), **kw)
        study.case(base)  # the base case must be valid on its own
        return study

    # -- cells -----------------------------------------------------------------------------------
    @property
    def kind(self) -> str:
        return "grid" if self.grid_axes else "samples"

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.grid_axes.values()) if self.grid_axes else (self.n_samples,)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.grid_axes) if self.grid_axes else ("sample",)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    def cells(self) -> list[dict]:
        """Per cell, the parameter values that differ from the base case."""
        # Cached on the instance (a frozen dataclass still has a __dict__): drawing and checking
        # thousands of samples is not free, and the cells are asked for several times.
        if "_cells" not in self.__dict__:
            object.__setattr__(self, "_cells", self._make_cells())
        return self.__dict__["_cells"]

    def _make_cells(self) -> list[dict]:
        if self.grid_axes:
            names = list(self.grid_axes)
            return [dict(zip(names, map(float, combo)))
                    for combo in itertools.product(*self.grid_axes.values())]
        return [dict(zip(self.scatter, map(float, row))) for row in self._sample_table().T]

    def _sample_table(self) -> np.ndarray:
        """(parameter, sample) values; one seeded generator, parameters drawn in config order."""
        rng = np.random.default_rng(self.seed)
        nominal_case = self.case({})
        rows = [sc.draw(rng, nominal_value(nominal_case, name), self.n_samples) for name, sc in self.scatter.items()]
        table = np.array(rows)
        for i, row in enumerate(table.T):
            try:
                self.case(dict(zip(self.scatter, map(float, row))))
            except ValidationError as err:
                raise ValidationError(f"samples[{i}].{err.field}",
                                      f"{str(err).split(': ', 1)[1]} (sampled case outside the model's "
                                      "range: reduce the scatter)") from None
        return table

    def case(self, values: dict) -> LoadCase:
        return build_case(values, self.base, self.extrapolate, self.table)

    # -- identity --------------------------------------------------------------------------------
    def to_config(self) -> dict:
        """A JSON-able description; :func:`hypoid.studies.config.study_from_config` rebuilds it."""
        cfg = {"task": self.task, "case": dict(self.base), "extrapolate": self.extrapolate,
               "frequencies": {"values": self.frequencies.tolist()}, "solver": self.settings.to_dict(),
               "jumps": {"refine": self.refine, "tol": self.tol}, "run": {"batch": self.batch}}
        if self.table is not None:  # inline, so the config rebuilds the study and its fingerprint covers the table
            cfg["table"] = {"source": self.table.source, "rows": self.table.frame.to_dict(orient="records")}
        if self.grid_axes:
            cfg["grid"] = {k: v.tolist() for k, v in self.grid_axes.items()}
        else:
            cfg["samples"] = {"n": self.n_samples, "seed": self.seed,
                              "scatter": {k: {"dist": s.dist, ("sd" if s.dist == "normal" else "half_width"): s.size,
                                              "relative": s.relative} for k, s in self.scatter.items()}}
        return cfg

    def fingerprint(self) -> str:
        """Hash of everything that determines the cells' results (not the batching)."""
        cfg = self.to_config()
        cfg.pop("run")
        return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:16]

    # -- work ------------------------------------------------------------------------------------
    def task_function(self) -> Callable:
        """The picklable function a backend runs on one batch ``[(index, case_dict), ...]``."""
        return partial(compute_batch, task=self.task, frequencies=self.frequencies,
                       settings=self.settings.to_dict(), refine=self.refine, tol=self.tol)

    def batches(self, todo: Sequence[int]) -> list[list[tuple[int, dict]]]:
        cells = self.cells()
        payload = [(i, self.case(cells[i]).to_dict()) for i in todo]
        return [payload[k:k + self.batch] for k in range(0, len(payload), self.batch)]


def compute_batch(batch: list[tuple[int, dict]], task: str, frequencies: np.ndarray, settings: dict,
                  refine: bool = True, tol: float = 1e-3) -> list[tuple[int, dict]]:
    """Run one batch of cells (on a worker).  Cases travel as plain dicts (exact floats)."""
    st = SolverSettings(**settings)
    out = []
    for i, case_dict in batch:
        case = LoadCase.from_dict(case_dict)
        # Looked up on the module at call time, so one definition serves maps and studies.
        if task == "jumps":
            out.append((i, boundary.boundary_cell(case, frequencies, st, refine=refine, tol=tol)))
        else:
            out.append((i, boundary.regime_cell(case, frequencies, st)))
    return out


# -- running --------------------------------------------------------------------------------------
@dataclass
class StudyRun:
    """What :func:`run_study` did: the dataset and which cells this run computed."""

    dataset: xr.Dataset
    computed: list[int]
    reused: int
    store: Path


def run_study(study: Study, store: str | Path, *, backend="local", scheduler: str | None = None,
              workers: int | None = None, client=None, resume: bool = False,
              progress: Callable[[int], None] | None = None,
              on_cell: Callable[[int], None] | None = None) -> StudyRun:
    """Compute the cells of ``study`` not yet in ``store`` and return the consolidated dataset.

    ``backend`` is ``"local"``, ``"dask"`` or a backend object (:mod:`hypoid.studies.backends`).  Each
    cell is written to ``store`` as soon as it arrives; with ``resume=True`` cells already there
    are kept and not recomputed (the store must belong to the same study).  ``progress(n)`` is
    called with the number of cells saved; ``on_cell(index)`` after each one (an exception raised
    there stops the study, keeping what was saved -- as an interrupt does).
    """
    cs = CellStore.open(store, study, resume=resume)
    done = cs.done()
    todo = [i for i in range(study.n_cells) if i not in done]
    computed: list[int] = []
    if todo:
        be = backend if not isinstance(backend, str) else make_backend(backend, scheduler, workers, client=client)
        # closing(): on an interrupt the generator's cleanup (cancel the outstanding tasks) runs
        # while the backend is still open, not later at garbage collection.
        with be, closing(be.imap_unordered(study.task_function(), study.batches(todo))) as arrivals:
            for _, results in arrivals:
                for i, cell in results:
                    cs.write(i, cell)
                    computed.append(i)
                    if progress is not None:
                        progress(1)
                    if on_cell is not None:
                        on_cell(i)
    return StudyRun(dataset=assemble(study, cs.read_all()), computed=computed, reused=len(done), store=cs.path)


# -- consolidation --------------------------------------------------------------------------------
def assemble(study: Study, cells: dict[int, dict]) -> xr.Dataset:
    """One Dataset from per-cell results (missing cells: NaN / -1 and ``done`` = 0)."""
    n, shape, dims = study.n_cells, study.shape, study.dims
    done = np.zeros(n, dtype="int8")
    done[list(cells)] = 1
    data = {"done": (dims, done.reshape(shape), {"long_name": "1 if the cell was computed"})}
    if study.task == "jumps":
        for name, dtype in JUMP_FIELDS.items():
            a = np.full(n, np.nan if dtype == "float64" else -1, dtype=dtype)
            for i, c in cells.items():
                a[i] = c[name]
            data[name] = (dims, a.reshape(shape), {"long_name": _LONG_NAMES[name]})
        n_slots = max([len(np.atleast_1d(c["jump_w"])) for c in cells.values()] + [1])
        for name, (dtype, fill) in JUMP_SLOTS.items():
            a = np.full((n, n_slots), fill, dtype=dtype)
            for i, c in cells.items():
                v = np.atleast_1d(c[name])
                a[i, :v.size] = v
            data[name] = (dims + ("jump",), a.reshape(shape + (n_slots,)), {"long_name": _LONG_NAMES[name]})
        data["worst_impact"][2].update(flag_values=np.arange(7, dtype="int8"),
                                       flag_meanings=" ".join(t.name for t in ImpactType))
    else:
        nw = study.frequencies.size
        for name, dtype in SWEEP_FIELDS.items():
            a = np.full((n, 2, nw), np.nan if dtype == "float64" else -1, dtype=dtype)
            for i, c in cells.items():
                a[i] = c[name]
            data[name] = (dims + ("direction", "frequency"), a.reshape(shape + (2, nw)),
                          {"long_name": _LONG_NAMES[name]})
        fs = np.full(n, np.nan)
        for i, c in cells.items():
            fs[i] = c["fs"]
        data["fs"] = (dims, fs.reshape(shape), {"long_name": _LONG_NAMES["fs"]})
    coords: dict = {}
    if study.grid_axes:
        coords.update({k: (k, v) for k, v in study.grid_axes.items()})
    else:
        coords["sample"] = np.arange(study.n_samples)
        table = np.array([[c[k] for k in study.scatter] for c in study.cells()]).T
        for k, row in zip(study.scatter, table):
            coords[k] = ("sample", row, {"long_name": f"Sampled {k}"})
    if study.task == "sweep":
        coords.update(direction=["up", "down"], frequency=study.frequencies)
    ds = xr.Dataset(data, coords=coords)
    if study.task == "jumps" and not study.grid_axes:
        ds = ds.merge(distribution(ds))

    ds.attrs.update(title=f"hypoid {study.kind} study ({study.task})", hypoid_version=__version__,
                    created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    study_json=json.dumps(study.to_config()), study_fingerprint=study.fingerprint(),
                    cells_done=int(done.sum()), cells_total=int(n))
    return ds


def distribution(ds: xr.Dataset) -> xr.Dataset:
    """Quantiles of max STD / Fs and the histogram of jump counts over the computed samples."""
    ok = ds["done"].values.ravel() == 1
    r = ds["max_std_over_fs"].values.ravel()[ok]
    nj = ds["n_jumps"].values.ravel()[ok].astype(int)
    values = np.arange(max(int(nj.max()) if nj.size else 0, 0) + 1)
    q = np.quantile(r, QUANTILES) if r.size else np.full(len(QUANTILES), np.nan)
    return xr.Dataset({
        "max_std_over_fs_quantiles": ("quantile", q, {"long_name": "Quantiles of max Fd STD / Fs over the samples"}),
        "n_jumps_count": ("n_jumps_value", np.bincount(nj, minlength=values.size).astype("int32"),
                          {"long_name": "Samples with this many jumps"}),
        "jump_probability": ((), float(np.mean(nj > 0)) if nj.size else np.nan,
                             {"long_name": "Fraction of samples with at least one jump"}),
    }, coords={"quantile": np.array(QUANTILES), "n_jumps_value": values})


_LONG_NAMES = {
    "n_jumps": "Jumps per sweep direction (max of up, down)", "n_jumps_up": "Jumps on the up branch",
    "n_jumps_down": "Jumps on the down branch", "max_std": "Max Fd STD over both branches",
    "fs": "Mean mesh force Fs = (1 + eta) Tp", "max_std_over_fs": "Max Fd STD / Fs",
    "criterion_jump": "1 if max STD > Fs (paper's criterion)", "contact_loss": "1 if some Fd trough <= 0",
    "criterion_agrees": "1 if the STD > Fs criterion agrees with detected jumps",
    "n_hysteresis": "Hysteresis intervals",
    "worst_impact": "Most severe impact type seen (codes ordered N1 < N2 < N3 < S1 < S2 < D)",
    "not_converged": "Points not converged / diverged",
    "jump_w": "Jump frequencies (located if refined), NaN padded", "jump_branch": "Branch of each jump (0 up, 1 down)",
    "jump_kind": "Kind of each jump (0 softening, 1 hardening)", "impact": "Tooth impact type code",
    "fd_std": "Fd STD", "status": "0 ok, 1 not converged, 2 diverged",
}


def write_dataset(ds: xr.Dataset, path: str | Path) -> None:
    """Write by suffix (``.nc`` netCDF4, ``.zarr`` store); a .nc file goes via a temporary
    name so a crash never leaves a truncated result under the final name."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".nc":
        tmp = path.with_name(path.name + ".tmp")
        ds.to_netcdf(tmp)
        tmp.replace(path)
    elif suffix == ".zarr":
        # Zarr format 2 with consolidated metadata: every reader opens it quickly and without
        # warnings (format 3 has no consolidated metadata in its specification yet).
        ds.to_zarr(path, mode="w", zarr_format=2, consolidated=True)
    else:
        raise ValidationError("output", f"unknown file type {suffix or str(path)!r}; use .nc or .zarr")


__all__ = ["Scatter", "Study", "StudyRun", "assemble", "build_case", "compute_batch", "distribution",
           "run_study", "write_dataset"]
