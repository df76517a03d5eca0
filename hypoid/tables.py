"""Mesh-parameter tables against load (tooth contact analysis output), and their interpolation.

File format (CSV, or JSON as a list of row objects), one row per load:

    tp, eta, lambda_p_a1, lambda_p_phase1_pi, ..., k_a2, k_phase2_pi, ..., e_a1, e_phase1_pi

Amplitudes ``<q>_a<n>`` in the quantity's unit, phases ``<q>_phase<n>_pi`` in multiples of pi
(as the paper prints them).  Any number of harmonics per quantity; a missing harmonic is zero.
The paper's Table 2 ships in this format (``hypoid/data/table2.csv``).
"""
from __future__ import annotations

import functools
import json
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import PchipInterpolator

from . import equation as eq
from .errors import ValidationError
from .model import HarmonicSeries, MeshParameters

_COLUMN = re.compile(r"^(lambda_p|lambda_g|k|e)_(a|phase)(\d+)(_pi)?$")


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
        if len(frame) == 0:
            raise ValidationError(source, "the table has no rows")
        for i, row in enumerate(frame.itertuples(index=False), start=1):
            for c, val in zip(cols, row):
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
            if path.suffix.lower() == ".json":
                rows = json.loads(path.read_text())
                if isinstance(rows, dict) and "rows" in rows:
                    rows = rows["rows"]
                if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
                    raise ValidationError(str(path), "expected a JSON list of row objects")
                frame = pd.DataFrame(rows)
            else:
                frame = pd.read_csv(path, comment="#", skipinitialspace=True)
        except (OSError, ValueError, pd.errors.ParserError) as err:
            if isinstance(err, ValidationError):
                raise
            raise ValidationError(str(path), f"cannot read mesh table: {err}") from None
        return cls(frame, source=path.name)

    def write(self, path) -> None:
        path = Path(path)
        if path.suffix.lower() == ".json":
            path.write_text(json.dumps(self.frame.to_dict(orient="records"), indent=1))
        else:
            self.frame.to_csv(path, index=False, float_format="%.10g")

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


@functools.lru_cache(maxsize=1)
def default_table() -> MeshTable:
    """The paper's Table 2 (Wang & Lim 2011), shipped as package data."""
    with resources.files("hypoid").joinpath("data/table2.csv").open() as fh:
        return MeshTable(pd.read_csv(fh), source="table2.csv")


def table_loads() -> list[float]:
    """The loads of the paper's Table 2: 0.99, 1.37, 2.01, 2.81, 3.27."""
    return default_table().rows()
