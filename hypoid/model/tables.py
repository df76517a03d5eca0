"""Mesh-parameter tables against load (tooth contact analysis output), and their interpolation.

File format (CSV, or JSON as a list of row objects), one row per load:

    tp, eta, lambda_p_a1, lambda_p_phase1_pi, ..., k_a2, k_phase2_pi, ..., e_a1, e_phase1_pi

Amplitudes ``<q>_a<n>`` in the quantity's unit, phases ``<q>_phase<n>_pi`` in multiples of pi
(as the paper prints them).  Any number of harmonics per quantity; a missing harmonic is zero.
The paper's Table 2 ships in this format (``hypoid/data/table2.csv``).  :meth:`MeshTable.from_bytes`
parses a file's contents without touching the disk (the dashboard's upload); a table's
:attr:`~MeshTable.digest` is a hash of its content, so equal tables compare (and cache) equal.
"""
from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import PchipInterpolator

from hypoid.model import layout as eq
from hypoid.model.errors import ValidationError
from hypoid.model.mesh import MAX_HARMONICS, HarmonicSeries, MeshParameters

_COLUMN = re.compile(r"^(lambda_p|lambda_g|k|e)_(a|phase)(\d+)(_pi)?$")
#: Largest table file accepted (bytes): a tooth-contact table is a few kB (Table 2 is 0.4 kB; 100
#: loads x 32 harmonics of all four quantities is ~300 kB), so a bigger file is a mistake and is
#: refused before it is parsed.
MAX_TABLE_BYTES = 1_000_000


class MeshTable:
    """Mesh parameters at a set of loads, interpolated in between (shape-preserving PCHIP).

    Phases are unwrapped along the load axis before interpolating, so a phase that crosses
    +-pi between two rows does not swing the long way round.
    """

    def __init__(self, frame: pd.DataFrame, source: str = "<table>"):
        self.source = source
        self.frame = self._validate(frame, source)
        self.tp = self.frame["tp"].to_numpy(float)
        self.nharm = {q: 0 for q in eq.QUANTITIES}
        for col in self.frame.columns:
            m = _COLUMN.match(col)
            if m:
                self.nharm[m.group(1)] = max(self.nharm[m.group(1)], int(m.group(3)))
        self._interp = {}
        for col in self.frame.columns:
            if col == "tp":
                continue
            y = self.frame[col].to_numpy(float)
            if "_phase" in col:
                y = np.unwrap(y * math.pi)  # radians, continuous along the load axis
            self._interp[col] = PchipInterpolator(self.tp, y, extrapolate=True) if len(self.tp) > 1 else None
        self._check_rows()
        # the content, not the file: column order, number formatting and the name do not count
        canonical = self.frame[sorted(self.frame.columns)].to_csv(index=False, float_format="%.17g")
        self.digest = hashlib.sha256(canonical.encode()).hexdigest()

    def __eq__(self, other):
        return isinstance(other, MeshTable) and other.digest == self.digest

    def __hash__(self):
        return hash(self.digest)

    def __repr__(self):
        return f"MeshTable({self.describe()})"

    def describe(self) -> str:
        """One line naming the table: source, loads and the start of its content hash."""
        lo, hi = self.tp_range
        return f"{self.source} ({len(self.tp)} loads, Tp {lo:g}–{hi:g}, sha256 {self.digest[:12]})"

    def _check_rows(self) -> None:
        """Every row's mesh within the engine's ranges (built as the engine gets it), so a bad value
        is named by its row and column now, not by a sweep at some load later.  Between rows each
        interpolated amplitude stays between its neighbouring rows' values (PCHIP is monotone
        there), so only sums of several amplitudes can still leave their range there."""
        for i, tp in enumerate(self.tp, start=1):
            try:
                self.mesh_at(tp)
            except ValidationError as err:
                raise ValidationError(f"{self.source}: row {i}, column {_column_of(err.field)!r}",
                                      str(err).split(": ", 1)[-1]) from None

    @staticmethod
    def _validate(frame: pd.DataFrame, source: str) -> pd.DataFrame:
        cols = [str(c).strip() for c in frame.columns]
        frame = frame.copy()
        frame.columns = cols
        for required in ("tp", "eta"):
            if required not in cols:
                raise ValidationError(f"{source}: column {required!r}", "missing")
        for c in cols:
            if c not in ("tp", "eta") and not _COLUMN.match(c):
                raise ValidationError(f"{source}: column {c!r}",
                                      "unknown column; expected tp, eta, <q>_a<n> or <q>_phase<n>_pi "
                                      "with q in lambda_p, lambda_g, k, e")
            m = _COLUMN.match(c)
            if m and m.group(2) == "phase" and not m.group(4):
                raise ValidationError(f"{source}: column {c!r}", "phase columns are in multiples of pi and end in _pi")
            if m and not 1 <= int(m.group(3)) <= MAX_HARMONICS:
                raise ValidationError(f"{source}: column {c!r}",
                                      f"harmonics are numbered 1 to {MAX_HARMONICS}, got {int(m.group(3))}")
        if len(set(cols)) < len(cols):
            dup = next(c for c in cols if cols.count(c) > 1)
            raise ValidationError(f"{source}: column {dup!r}", "appears more than once")
        if len(frame) == 0:
            raise ValidationError(source, "the table has no rows")
        for i, row in enumerate(frame.itertuples(index=False), start=1):
            for c, val in zip(cols, row):
                if val is None or (isinstance(val, float) and math.isnan(val)):
                    raise ValidationError(f"{source}: row {i}, column {c!r}", "missing value")
                try:
                    x = float(val)
                except (TypeError, ValueError):
                    raise ValidationError(f"{source}: row {i}, column {c!r}", f"not a number: {val!r}") from None
                if not math.isfinite(x):
                    raise ValidationError(f"{source}: row {i}, column {c!r}", f"must be finite, got {val!r}")
                if c == "tp" and x < 0:
                    raise ValidationError(f"{source}: row {i}, column 'tp'", f"load must be >= 0, got {x}")
                if c == "eta" and x <= 0:
                    raise ValidationError(f"{source}: row {i}, column 'eta'", f"must be > 0, got {x}")
                m = _COLUMN.match(c)
                if m and m.group(2) == "a" and x < 0:
                    raise ValidationError(f"{source}: row {i}, column {c!r}", f"amplitudes must be >= 0, got {x}")
        frame = frame.astype(float)
        tp = frame["tp"].to_numpy()
        if np.any(np.diff(tp) <= 0):
            bad = int(np.argmax(np.diff(tp) <= 0)) + 2
            raise ValidationError(f"{source}: row {bad}, column 'tp'", "loads must increase strictly from row to row")
        return frame.reset_index(drop=True)

    # -- IO ---------------------------------------------------------------------------------
    @classmethod
    def read(cls, path) -> "MeshTable":
        path = Path(path)
        try:
            size = path.stat().st_size
            if size > MAX_TABLE_BYTES:  # checked before reading: never load a huge file
                raise ValidationError(str(path), f"{size} bytes; a mesh table is at most {MAX_TABLE_BYTES} bytes")
            data = path.read_bytes()
        except OSError as err:
            raise ValidationError(str(path), f"cannot read mesh table: {err}") from None
        return cls.from_bytes(data, path.name)

    @classmethod
    def from_bytes(cls, data: bytes, filename: str = "table.csv") -> "MeshTable":
        """The table in a file's contents (an upload; nothing touches the disk): JSON if
        ``filename`` ends in ``.json`` (a list of row objects, or ``{"rows": [...]}``), else CSV.
        Every error is a :class:`ValidationError` naming the file (and the row and column)."""
        name = Path(str(filename or "table.csv")).name  # a bare name: error messages show no client paths
        if len(data) > MAX_TABLE_BYTES:
            raise ValidationError(name, f"{len(data)} bytes; a mesh table is at most {MAX_TABLE_BYTES} bytes")
        try:
            text = bytes(data).decode("utf-8-sig")  # a spreadsheet's byte-order mark is not part of 'tp'
        except UnicodeDecodeError:
            raise ValidationError(name, "not UTF-8 text (expected a CSV or JSON mesh table)") from None
        try:
            if name.lower().endswith(".json"):
                rows = json.loads(text)
                if isinstance(rows, dict) and "rows" in rows:
                    rows = rows["rows"]
                if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
                    raise ValidationError(name, "expected a JSON list of row objects")
                frame = pd.DataFrame(rows)
            else:
                frame = pd.read_csv(io.StringIO(text), comment="#", skipinitialspace=True)
        except (ValueError, RecursionError) as err:  # JSON and pandas parser errors are ValueErrors
            if isinstance(err, ValidationError):
                raise
            raise ValidationError(name, f"cannot read mesh table: {err}") from None
        return cls(frame, source=name)

    def to_bytes(self, filename: str = "table.csv") -> bytes:
        """The table in the format :meth:`from_bytes` reads (JSON if ``filename`` ends in .json)."""
        if str(filename).lower().endswith(".json"):
            return json.dumps(self.frame.to_dict(orient="records"), indent=1).encode()
        return self.frame.to_csv(index=False, float_format="%.10g").encode()

    def write(self, path) -> None:
        path = Path(path)
        path.write_bytes(self.to_bytes(path.name))

    # -- interpolation ------------------------------------------------------------------------
    @property
    def tp_range(self) -> tuple[float, float]:
        return float(self.tp[0]), float(self.tp[-1])

    def value(self, col: str, tp: float) -> float:
        if col not in self._interp:
            return 0.0
        f = self._interp[col]
        return float(self.frame[col].iloc[0]) * (math.pi if "_phase" in col else 1.0) if f is None else float(f(tp))

    def mesh_at(self, tp: float, extrapolate: bool = False) -> MeshParameters:
        """Mesh parameters at load ``tp`` (exact at table rows, PCHIP in between)."""
        try:
            tp = float(tp)
        except (TypeError, ValueError):
            raise ValidationError("tp", f"expected a number, got {tp!r}") from None
        lo, hi = self.tp_range
        if not math.isfinite(tp):
            raise ValidationError("tp", f"must be finite, got {tp}")
        if not extrapolate and not (lo - 1e-12 <= tp <= hi + 1e-12):
            raise ValidationError("tp", f"{tp} is outside the table's load range [{lo}, {hi}]; "
                                        "pass extrapolate=True to extrapolate the mesh parameters")
        series = {}
        for q in eq.QUANTITIES:
            n = max(self.nharm[q], 1)
            amps = [max(0.0, self.value(f"{q}_a{i}", tp)) for i in range(1, n + 1)]
            phs = [self.value(f"{q}_phase{i}_pi", tp) for i in range(1, n + 1)]
            series[q] = HarmonicSeries(q, amps, phs)
        return MeshParameters(eta=self.value("eta", tp), **series)

    def rows(self) -> list[float]:
        return [float(x) for x in self.tp]


def _column_of(field: str) -> str:
    """The table column of a model field: ``k.amplitudes[0]`` -> ``k_a1``, ``e.phases[1]`` ->
    ``e_phase2_pi``, ``k.amplitudes`` (their sum) -> ``k_a*``."""
    m = re.match(r"^(\w+)\.(amplitudes|phases)(?:\[(\d+)\])?$", field)
    if not m:
        return field
    q, what, n = m.groups()
    n = "*" if n is None else str(int(n) + 1)
    return f"{q}_a{n}" if what == "amplitudes" else f"{q}_phase{n}_pi"


@functools.lru_cache(maxsize=1)
def default_table() -> MeshTable:
    """The paper's Table 2 (Wang & Lim 2011), shipped as package data."""
    with resources.files("hypoid").joinpath("data/table2.csv").open() as fh:
        return MeshTable(pd.read_csv(fh), source="table2.csv")


def table_loads() -> list[float]:
    """The loads of the paper's Table 2: 0.99, 1.37, 2.01, 2.81, 3.27."""
    return default_table().rows()
