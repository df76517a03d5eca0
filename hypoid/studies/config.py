"""Study config files (JSON or TOML) for ``hypoid study --config FILE``.

Example (TOML)::

    task = "jumps"                      # or "sweep": Fd STD and impact type per branch point

    table = "tca.csv"                   # optional mesh table (path relative to the config file);
                                        # default the paper's Table 2
    [case]                              # the base case; tp selects the table's mesh
    tp = 2.01
    zeta = 0.04

    [frequencies]
    w_min = 0.7
    w_max = 1.3
    w_step = 0.01                       # or: values = [0.9, 1.0, 1.1]

    [solver]                            # any SolverSettings field
    steps_per_period = 256

    [grid]                              # a grid study ...
    tp = { lo = 1.37, hi = 2.81, n = 5 }
    zeta = [0.04, 0.08]

    # [samples]                         # ... or a Monte Carlo study (exactly one of the two)
    # n = 200
    # seed = 1
    # scatter.k_a1 = { dist = "normal", sd = 0.005 }
    # scatter.e_phi1 = { dist = "uniform", half_width = 0.1 }
    # scatter.eta = { dist = "normal", sd = 0.02, relative = true }

    [jumps]
    refine = true
    tol = 1e-3

    [run]
    batch = 1                           # cells per task

Every error names the field (``grid.zeta[2]``, ``samples.scatter.k_a1.sd``, ``solver.rtol``).
"""
from __future__ import annotations

import math
import numbers
from pathlib import Path

import numpy as np
import pandas as pd

from hypoid.model.errors import ValidationError
from hypoid.model.files import read_document
from hypoid.model.tables import MeshTable
from hypoid.solve.settings import SolverSettings
from hypoid.solve.sweep import frequency_grid
from hypoid.studies.study import MAX_CELLS, Scatter, Study, check_parameter

#: A config is a few lines; anything bigger is a mistake (or an attack on the parser).
MAX_CONFIG_BYTES = 256 * 1024
TOP_LEVEL = ("task", "case", "extrapolate", "table", "frequencies", "solver", "grid", "samples", "jumps", "run")


def load_config(path) -> dict:
    """Read a ``.json`` or ``.toml`` config into a dict (size-limited, parse errors named)."""
    return read_document(path, "config", "a study config", max_bytes=MAX_CONFIG_BYTES)


def _table(cfg: dict, key: str, allowed: tuple[str, ...] | None = None) -> dict:
    v = cfg.get(key, {})
    if not isinstance(v, dict):
        raise ValidationError(key, f"expected a table / object, got {type(v).__name__}")
    if allowed is not None:
        _no_unknown(v, allowed, key)
    return v


def _no_unknown(d: dict, allowed, where: str) -> None:
    for k in d:
        if k not in allowed:
            raise ValidationError(f"{where}.{k}" if where else k,
                                  f"unknown field; expected one of {', '.join(allowed)}")


def _number(v, where: str, integer: bool = False) -> float:
    ok = isinstance(v, numbers.Integral) if integer else isinstance(v, numbers.Real)
    if isinstance(v, bool) or not ok or not math.isfinite(float(v)):
        raise ValidationError(where, f"expected a finite {'integer' if integer else 'number'}, got {v!r}")
    return int(v) if integer else float(v)


def _values(v, where: str) -> np.ndarray:
    """A list of numbers, or ``{lo, hi, n}`` (n values, ends included)."""
    if isinstance(v, dict):
        _no_unknown(v, ("lo", "hi", "n"), where)
        for k in ("lo", "hi", "n"):
            if k not in v:
                raise ValidationError(f"{where}.{k}", "missing (a range is {lo, hi, n})")
        lo, hi = _number(v["lo"], f"{where}.lo"), _number(v["hi"], f"{where}.hi")
        n = _number(v["n"], f"{where}.n", integer=True)
        if not 1 <= n <= MAX_CELLS:
            raise ValidationError(f"{where}.n", f"expected 1..{MAX_CELLS}, got {n}")
        if n > 1 and not hi > lo:
            raise ValidationError(f"{where}.hi", f"must exceed lo = {lo}")
        # rounded as `hypoid map`'s LO:HI:N grids are, so both name the same cases
        return np.round(np.linspace(lo, hi, n), 12) if n > 1 else np.array([lo])
    if not isinstance(v, list):
        raise ValidationError(where, "expected a list of numbers or {lo, hi, n}")
    if len(v) > MAX_CELLS:
        raise ValidationError(where, f"{len(v)} values; at most {MAX_CELLS}")
    return np.array([_number(x, f"{where}[{i}]") for i, x in enumerate(v)])


def _mesh_table(v, base_dir):
    """The config's ``table``: a file path (relative to ``base_dir``) or, as :meth:`Study.to_config`
    writes it, ``{source, rows}`` inline."""


    if isinstance(v, str):
        return MeshTable.read(Path(base_dir or ".") / v)
    if not isinstance(v, dict) or not isinstance(v.get("rows"), list) or not all(isinstance(r, dict)
                                                                                 for r in v["rows"]):
        raise ValidationError("table", "expected a mesh table file name, or {source, rows} with rows a list of "
                                       "row objects")
    _no_unknown(v, ("source", "rows"), "table")
    return MeshTable(pd.DataFrame(v["rows"]), source=str(v.get("source", "table")))


def study_from_config(cfg: dict, base_dir=None, table=None) -> Study:
    """Validate a config dict (from :func:`load_config`) and build its :class:`Study`.

    ``base_dir``: where a ``table`` file named in the config is (the config file's directory);
    ``table``: a :class:`~hypoid.model.tables.MeshTable` replacing the config's (``--table``)."""
    if not isinstance(cfg, dict):
        raise ValidationError("config", "the top level must be a table / object")
    _no_unknown(cfg, TOP_LEVEL, "")
    task = cfg.get("task", "jumps")
    if not isinstance(task, str):
        raise ValidationError("task", f"expected a string, got {task!r}")
    extrapolate = cfg.get("extrapolate", False)
    if not isinstance(extrapolate, bool):
        raise ValidationError("extrapolate", f"expected true or false, got {extrapolate!r}")

    base = {}
    for k, v in _table(cfg, "case").items():
        if k == "damping":
            if not isinstance(v, str):
                raise ValidationError("case.damping", f"expected a string, got {v!r}")
            base[k] = v
            continue
        check_parameter(k, f"case.{k}")
        base[k] = _number(v, f"case.{k}")

    fr = _table(cfg, "frequencies", ("w_min", "w_max", "w_step", "values"))
    if "values" in fr:
        if len(fr) > 1:
            raise ValidationError("frequencies.values", "give values or w_min/w_max/w_step, not both")
        w = np.unique(_values(fr["values"], "frequencies.values"))
    else:
        w = frequency_grid(*(_number(fr[k], f"frequencies.{k}") if k in fr else d
                             for k, d in (("w_min", 0.1), ("w_max", 2.5), ("w_step", 0.01))))

    solver = _table(cfg, "solver")
    try:
        settings = SolverSettings(**solver)
    except ValidationError as err:
        raise ValidationError(f"solver.{err.field}", str(err).split(": ", 1)[1]) from None
    except ValueError as err:  # param's own bound / type checks
        raise ValidationError("solver", str(err)) from None

    jumps = _table(cfg, "jumps", ("refine", "tol"))
    refine = jumps.get("refine", True)
    if not isinstance(refine, bool):
        raise ValidationError("jumps.refine", f"expected true or false, got {refine!r}")
    tol = _number(jumps.get("tol", 1e-3), "jumps.tol")
    run = _table(cfg, "run", ("batch",))
    batch = _number(run.get("batch", 1), "run.batch", integer=True)
    if table is None and "table" in cfg:
        table = _mesh_table(cfg["table"], base_dir)
    common = dict(base=base, frequencies=w, settings=settings, task=task, refine=refine, tol=tol, batch=batch,
                  extrapolate=extrapolate, table=table)

    has_grid, has_samples = "grid" in cfg, "samples" in cfg
    if has_grid == has_samples:
        raise ValidationError("grid", "give exactly one of [grid] (a grid study) or [samples] (Monte Carlo)")
    if has_grid:
        grid = _table(cfg, "grid")
        axes = {}
        for k, v in grid.items():
            check_parameter(k, f"grid.{k}")
            axes[k] = _values(v, f"grid.{k}")
        return Study.grid(axes, **common)
    samples = _table(cfg, "samples", ("n", "seed", "scatter"))
    if "n" not in samples:
        raise ValidationError("samples.n", "missing (how many samples to draw)")
    n = _number(samples["n"], "samples.n", integer=True)
    seed = _number(samples.get("seed", 0), "samples.seed", integer=True)
    scatter = {}
    for k, spec in _table(samples, "scatter").items():
        where = f"samples.scatter.{k}"
        check_parameter(k, where)
        if not isinstance(spec, dict):
            raise ValidationError(where, "expected {dist = \"normal\", sd = ...} or {dist = \"uniform\", half_width = ...}")
        dist = spec.get("dist", "normal")
        if dist not in ("normal", "uniform"):
            raise ValidationError(f"{where}.dist", f"expected normal or uniform, got {dist!r}")
        size_key = "sd" if dist == "normal" else "half_width"
        _no_unknown(spec, ("dist", size_key, "relative"), where)
        if size_key not in spec:
            raise ValidationError(f"{where}.{size_key}", f"missing (the {dist} scatter's size)")
        size = _number(spec[size_key], f"{where}.{size_key}")
        if size <= 0:
            raise ValidationError(f"{where}.{size_key}", f"must be > 0, got {size}")
        relative = spec.get("relative", False)
        if not isinstance(relative, bool):
            raise ValidationError(f"{where}.relative", f"expected true or false, got {relative!r}")
        scatter[k] = Scatter(dist, size, relative)
    return Study.samples(n, scatter, seed=seed, **common)


__all__ = ["MAX_CONFIG_BYTES", "load_config", "study_from_config"]
