"""The second parameter ``lambda`` of the boundary curves, and the checks of the frequency interval.

``lambda`` is ``tp`` (by default with the table's load-dependent mesh for a case that comes from
a mesh table, or the case's own mesh held fixed), ``zeta``, ``eta`` or ``coast_ratio``.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from hypoid.analysis.orbits import steps_of
from hypoid.model import layout as eq
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.model.tables import default_table
from hypoid.solve.settings import resolve_settings

PARAMETERS = ("tp", "zeta", "eta", "coast_ratio")
#: Largest value a fixed-mesh parameter may take (a curve reaching it stops and says so).
PARAMETER_CAPS = {"tp": (1e-3, 50.0), "zeta": (1e-4, 1.0), "eta": (1e-3, 100.0), "coast_ratio": (1e-3, 10.0)}


def mesh_matches_table(case: LoadCase, table) -> bool:
    """True if ``case``'s mesh is the table's mesh at ``case.tp`` (a case from the table)."""
    try:
        ref = LoadCase.from_table(case.tp, zeta=case.zeta, table=table, extrapolate=False)
    except ValidationError:
        return False
    a, b = case.to_array(), ref.to_array()
    return a.shape == b.shape and bool(np.allclose(a[eq.ETA:], b[eq.ETA:], rtol=0, atol=1e-12)
                                       ) and a[eq.COAST_RATIO] == 1.0 and a[eq.DAMPING_MODEL] == 0.0


class ParameterPath:
    """The kernels' parameter array as a function of one case parameter ``lambda``.

    ``tp`` with ``fixed_mesh=False`` follows the mesh table (PCHIP in load, as
    :meth:`LoadCase.from_table`): eta and every harmonic move with Tp, and lambda is confined to
    the table's load range unless ``extrapolate``.  Otherwise only the one entry changes.
    ``fixed_mesh=None`` picks the table reading for a case whose mesh is the table's at its Tp.
    """

    def __init__(self, case: LoadCase, parameter: str = "tp", *, fixed_mesh: bool | None = None,
                 table=None, extrapolate: bool = False):

        if not isinstance(case, LoadCase):
            raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
        if parameter not in PARAMETERS:
            raise ValidationError("parameter", f"unknown parameter {parameter!r}; expected one of {list(PARAMETERS)}")
        self._case = case
        self._zeta = None
        self.parameter = parameter
        self.table = default_table() if table is None else table
        self.extrapolate = bool(extrapolate)
        self.base = case.to_array()
        self.index = {"tp": eq.TP, "zeta": eq.ZETA, "eta": eq.ETA, "coast_ratio": eq.COAST_RATIO}[parameter]
        if fixed_mesh is None:
            fixed_mesh = not (parameter == "tp" and mesh_matches_table(case, self.table))
        if parameter == "tp" and not fixed_mesh and not mesh_matches_table(case, self.table):
            raise ValidationError("fixed_mesh", "the case's mesh is not the table's at its load: "
                                                "vary Tp with fixed_mesh=True (or use LoadCase.from_table)")
        self.table_mesh = parameter == "tp" and not fixed_mesh
        lo, hi = PARAMETER_CAPS[parameter]
        if self.table_mesh and not self.extrapolate:
            lo, hi = self.table.tp_range
        self.bounds = (float(lo), float(hi))
        self.value0 = float(self.base[self.index])
        if self.table_mesh:
            nh = int(self.base[eq.NHARM])
            # the prm entries the table fills: (index, column, is_amplitude)
            self._cols = [(eq.ETA, "eta", False)]
            for qi, q in enumerate(eq.QUANTITIES):
                for n in range(1, nh + 1):
                    i = eq.harmonic_offset(qi, n, nh)
                    self._cols.append((i, f"{q}_a{n}", True))
                    self._cols.append((i + 1, f"{q}_phase{n}_pi", False))
            self._idx = np.array([c[0] for c in self._cols])
            self._amp = np.array([c[2] for c in self._cols])
            # all the table's PCHIP pieces in one piecewise polynomial (same breakpoints, the
            # coefficients stacked): one evaluation per call instead of one per column
            from scipy.interpolate import PPoly

            self._const = np.array([self.table.value(c[1], self.value0) for c in self._cols])
            interp = getattr(self.table, "_interp", {})
            self._var = np.array([interp.get(c[1]) is not None for c in self._cols])
            self._ppoly = None
            if self._var.any():
                polys = [interp[c[1]] for c in self._cols if interp.get(c[1]) is not None]
                coef = np.stack([p.c for p in polys], axis=-1)
                self._ppoly = PPoly(coef, polys[0].x, extrapolate=True)

    @property
    def case(self) -> LoadCase:
        """The case at ``value0`` (for a path from :meth:`at_zeta`, built on first use)."""
        if self._zeta is not None:
            self._case, self._zeta = self._case.copy(zeta=self._zeta), None
        return self._case

    def at_zeta(self, zeta: float) -> "ParameterPath":
        """The same path with the damping ratio ``zeta``: the parameter array's one entry changed
        (what a new path from ``case.copy(zeta=zeta)`` computes, without building the case's param
        objects -- tens of ms each, and a continuation in zeta makes one per step)."""
        if self.parameter == "zeta":
            raise ValidationError("parameter", "at_zeta on a path in zeta")
        out = copy.copy(self)
        out.base = self.base.copy()
        out.base[eq.ZETA] = float(zeta)
        out._case, out._zeta = self.case, float(zeta)
        return out

    @property
    def mode(self) -> str:
        """``table`` (load-dependent mesh) or ``fixed`` (the case's mesh held fixed)."""
        return "table" if self.table_mesh else "fixed"

    def inside(self, value: float) -> bool:
        lo, hi = self.bounds
        return lo - 1e-12 <= value <= hi + 1e-12

    def prm(self, value: float) -> np.ndarray:
        """The parameter array at ``lambda = value`` (no range check: see :meth:`inside`)."""
        out = self.base.copy()
        out[self.index] = value
        if self.table_mesh:
            # the same PCHIP values as MeshTable.mesh_at (amplitudes clipped at 0), without
            # building param objects: this runs a few times per Newton iteration
            vals = self._const.copy()
            if self._ppoly is not None:
                vals[self._var] = self._ppoly(value)
            out[self._idx] = np.where(self._amp, np.maximum(vals, 0.0), vals)
        return out

    def case_at(self, value: float) -> LoadCase:
        if self.table_mesh:
            return LoadCase.from_table(value, zeta=self.case.zeta, table=self.table, extrapolate=True)
        return self.case.copy(**{self.parameter: float(value)})

    def describe(self) -> str:
        if self.parameter == "tp":
            return ("Tp with the table's load-dependent mesh" if self.table_mesh
                    else "Tp with the case's mesh held fixed")
        return self.parameter



def check_interval(w_min, w_max):
    try:
        w_min, w_max = float(w_min), float(w_max)
    except (TypeError, ValueError):
        raise ValidationError("w_min", "expected numbers") from None
    if not (math.isfinite(w_min) and w_min > 0):
        raise ValidationError("w_min", f"must be finite and > 0, got {w_min}")
    if not (math.isfinite(w_max) and w_max > w_min):
        raise ValidationError("w_max", f"must be finite and > w_min = {w_min}, got {w_max}")
    return w_min, w_max


def steps_of_settings(settings):

    return steps_of(resolve_settings(settings))
