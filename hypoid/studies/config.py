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
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
import pandas as pd
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, StrictBool, StrictInt,
                      StrictStr, Tag, ValidationInfo, field_validator)
from pydantic import ValidationError as SchemaError

from hypoid.model.errors import ValidationError
from hypoid.model.files import read_document
from hypoid.model.tables import MeshTable
from hypoid.solve.settings import SolverSettings
from hypoid.solve.sweep import frequency_grid
from hypoid.studies.study import MAX_CELLS, Scatter, Study, check_parameter

#: A config is a few lines; anything bigger is a mistake (or an attack on the parser).
MAX_CONFIG_BYTES = 256 * 1024


def _finite_number(v):
    # Booleans are not numbers here (TOML ``true`` for a load is a typo, not 1.0), nor are strings.
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
        raise ValueError("expected a finite number")
    return float(v)


Number = Annotated[float, BeforeValidator(_finite_number)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Range(_Section):
    """``{lo, hi, n}``: n values, ends included (``hypoid map``'s ``LO:HI:N``)."""

    lo: Number
    n: Annotated[StrictInt, Field(ge=1, le=MAX_CELLS)]
    hi: Number

    @field_validator("hi")
    @classmethod
    def _above_lo(cls, hi, info: ValidationInfo):
        lo, n = info.data.get("lo"), info.data.get("n")
        if lo is not None and n is not None and n > 1 and not hi > lo:
            raise ValueError(f"must exceed lo = {lo}")
        return hi

    def values(self) -> np.ndarray:
        # rounded as `hypoid map`'s LO:HI:N grids are, so both name the same cases
        return np.round(np.linspace(self.lo, self.hi, self.n), 12) if self.n > 1 else np.array([self.lo])


#: A list of numbers or a range; the tag picks the form, so an error speaks of the form given.
Values = Annotated[
    Union[Annotated[Range, Tag("range")], Annotated[list[Number], Field(max_length=MAX_CELLS), Tag("list")]],
    Discriminator(lambda v: "range" if isinstance(v, (dict, Range)) else "list"),
]
_TAGS = {"range", "list"}


def values_of(v) -> np.ndarray:
    return v.values() if isinstance(v, Range) else np.asarray(v, dtype=float)


class Frequencies(_Section):
    w_min: Number = 0.1
    w_max: Number = 2.5
    w_step: Number = 0.01
    values: Values | None = None

    def grid(self) -> np.ndarray:
        if self.values is not None:
            if self.model_fields_set - {"values"}:
                raise ValidationError("frequencies.values", "give values or w_min/w_max/w_step, not both")
            return np.unique(values_of(self.values))
        return frequency_grid(self.w_min, self.w_max, self.w_step)


class ScatterSpec(_Section):
    dist: Literal["normal", "uniform"] = "normal"
    sd: Annotated[Number, Field(gt=0)] | None = None
    half_width: Annotated[Number, Field(gt=0)] | None = None
    relative: StrictBool = False

    def scatter(self, where: str) -> Scatter:
        size_key = "sd" if self.dist == "normal" else "half_width"
        other = "half_width" if size_key == "sd" else "sd"
        if other in self.model_fields_set:
            raise ValidationError(f"{where}.{other}", f"not a field of a {self.dist} scatter; use {size_key}")
        size = getattr(self, size_key)
        if size is None:
            raise ValidationError(f"{where}.{size_key}", f"missing (the {self.dist} scatter's size)")
        return Scatter(self.dist, size, self.relative)


class Samples(_Section):
    n: Annotated[StrictInt, Field(ge=1, le=MAX_CELLS)]
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    scatter: dict[str, ScatterSpec] = {}


class Jumps(_Section):
    refine: StrictBool = True
    tol: Annotated[Number, Field(gt=0)] = 1e-3


class Run(_Section):
    batch: Annotated[StrictInt, Field(ge=1)] = 1


class InlineTable(_Section):
    """A mesh table written inline, as :meth:`Study.to_config` does."""

    source: StrictStr = "table"
    rows: list[dict[str, Any]]


class StudyConfig(_Section):
    """The schema of a study config; :func:`study_from_config` turns it into a :class:`Study`."""

    task: StrictStr = "jumps"
    case: dict[str, Union[StrictStr, Number]] = {}
    extrapolate: StrictBool = False
    table: Union[StrictStr, InlineTable, None] = None
    frequencies: Frequencies = Frequencies()
    solver: dict[str, Any] = {}
    grid: dict[str, Values] | None = None
    samples: Samples | None = None
    jumps: Jumps = Jumps()
    run: Run = Run()


def load_config(path) -> dict:
    """Read a ``.json`` or ``.toml`` config into a dict (size-limited, parse errors named)."""
    return read_document(path, "config", "a study config", max_bytes=MAX_CONFIG_BYTES)


def _field_path(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part not in _TAGS and not str(part).startswith(("function-", "union[", "[key]")):
            out += f".{part}" if out else str(part)
    return out


def _section_fields(loc) -> list[str]:
    """The fields allowed where ``loc`` points (for an unknown-field message)."""
    model = StudyConfig
    for part in loc[:-1]:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:  # a list index or a key of a {name: section} table
            continue
        args = get_args(field.annotation) or (field.annotation,)
        args = [b for a in args for b in (get_args(a)[1:] if get_origin(a) is dict else (a,))]  # dict values
        nested = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if nested:
            model = nested[0]
    return list(model.model_fields)


def _schema_error(err: SchemaError) -> ValidationError:
    """The first schema error as one :class:`ValidationError` naming the field, as the CLI prints it."""
    e = err.errors(include_url=False)[0]
    where = _field_path(e["loc"]) or "config"
    if e["type"] == "extra_forbidden":
        return ValidationError(where, f"unknown field; expected one of {', '.join(_section_fields(e['loc']))}")
    if e["type"] == "missing":
        return ValidationError(where, "missing")
    return ValidationError(where, f"{e['msg'].removeprefix('Value error, ')}, got {e['input']!r}"
                           if not isinstance(e["input"], (dict, list)) else e["msg"])


def _mesh_table(v, base_dir):
    """The config's ``table``: a file path (relative to ``base_dir``) or an inline table."""
    if isinstance(v, str):
        return MeshTable.read(Path(base_dir or ".") / v)
    return MeshTable(pd.DataFrame(v.rows), source=v.source)


def study_from_config(cfg: dict, base_dir=None, table=None) -> Study:
    """Validate a config dict (from :func:`load_config`) and build its :class:`Study`.

    ``base_dir``: where a ``table`` file named in the config is (the config file's directory);
    ``table``: a :class:`~hypoid.model.tables.MeshTable` replacing the config's (``--table``)."""
    if not isinstance(cfg, dict):
        raise ValidationError("config", "the top level must be a table / object")
    try:
        c = StudyConfig.model_validate(cfg)
    except SchemaError as err:
        raise _schema_error(err) from None

    base = {}
    for k, v in c.case.items():
        if k == "damping":
            if not isinstance(v, str):
                raise ValidationError("case.damping", f"expected a string, got {v!r}")
        else:
            check_parameter(k, f"case.{k}")
            if isinstance(v, str):
                raise ValidationError(f"case.{k}", f"expected a finite number, got {v!r}")
        base[k] = v
    try:
        settings = SolverSettings(**c.solver)
    except ValidationError as err:
        raise ValidationError(f"solver.{err.field}", str(err).split(": ", 1)[1]) from None
    except (ValueError, TypeError) as err:  # param's own bound / type checks
        raise ValidationError("solver", str(err)) from None
    if table is None and c.table is not None:
        table = _mesh_table(c.table, base_dir)
    common = dict(base=base, frequencies=c.frequencies.grid(), settings=settings, task=c.task,
                  refine=c.jumps.refine, tol=c.jumps.tol, batch=c.run.batch, extrapolate=c.extrapolate, table=table)

    if (c.grid is None) == (c.samples is None):
        raise ValidationError("grid", "give exactly one of [grid] (a grid study) or [samples] (Monte Carlo)")
    if c.grid is not None:
        axes = {}
        for k, v in c.grid.items():
            check_parameter(k, f"grid.{k}")
            axes[k] = values_of(v)
        return Study.grid(axes, **common)
    scatter = {}
    for k, spec in c.samples.scatter.items():
        where = f"samples.scatter.{k}"
        check_parameter(k, where)
        scatter[k] = spec.scatter(where)
    return Study.samples(c.samples.n, scatter, seed=c.samples.seed, **common)


__all__ = ["MAX_CONFIG_BYTES", "StudyConfig", "load_config", "study_from_config"]
