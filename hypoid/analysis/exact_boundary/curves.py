"""The boundary curves as data: one curve, a cusp, all curves of a case; dict, Dataset, JSON/netCDF."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError


@dataclass
class BoundaryCurve:
    """One curve in (w, lambda): ``kind`` is ``grazing``, ``back_grazing``, ``fold`` or
    ``period_doubling``.

    Per point: ``w``, ``value`` (lambda), the orbit's phase-0 state ``p0``, ``v0`` (folds/PD/back
    grazing), ``other_multiplier`` (folds/PD: the multiplier that is not +-1; back grazing: the
    orbit's largest multiplier modulus; grazing: the touching time within the period, ``t_touch``
    in JSON), and ``label``: for a fold, ``jump`` when the other multiplier is inside the unit
    circle (the fold joins a stable orbit and a saddle: a jump the sweeps see) or ``unstable``
    (between unstable orbits: no jump); for a period doubling, ``stable`` / ``unstable``
    likewise; for grazing ``drive`` (p_min = 1 of the contact orbit); for back grazing (p_min =
    -1 of the impacting orbit: the back-side contact begins) ``stable`` / ``unstable`` by the orbit.
    ``stop_reason`` says why each end of the curve ends.
    """

    kind: str
    parameter: str
    w: np.ndarray
    value: np.ndarray
    label: list
    p0: np.ndarray = None
    v0: np.ndarray = None
    other_multiplier: np.ndarray = None
    stop_reason: str = ""

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "parameter": self.parameter, "w": [float(x) for x in self.w],
             "value": [float(x) for x in self.value], "label": list(self.label),
             "stop_reason": self.stop_reason}
        if self.p0 is not None:
            d["p0"] = [float(x) for x in self.p0]
            d["v0"] = [float(x) for x in self.v0]
        if self.other_multiplier is not None:
            # grazing curves keep the touching time in this slot (no multiplier there)
            key = "t_touch" if self.kind == "grazing" else "other_multiplier"
            d[key] = [float(x) for x in self.other_multiplier]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "BoundaryCurve":
        arr = (lambda k: None if k not in d else np.asarray(d[k], float))
        return cls(kind=d["kind"], parameter=d["parameter"], w=arr("w"), value=arr("value"),
                   label=list(d["label"]), p0=arr("p0"), v0=arr("v0"),
                   other_multiplier=arr("t_touch" if d["kind"] == "grazing" else "other_multiplier"),
                   stop_reason=d.get("stop_reason", ""))


@dataclass
class Cusp:
    """Where the two folds of a hysteresis loop meet: the jump ends at ``value``."""

    w: float
    value: float
    p0: float
    v0: float
    observable: bool

    def to_dict(self) -> dict:
        return {"w": float(self.w), "value": float(self.value), "p0": float(self.p0),
                "v0": float(self.v0), "observable": bool(self.observable)}


@dataclass
class BoundaryCurves:
    """The exact boundary curves of one case over ``[w_min, w_max]`` in ``parameter``.

    ``critical`` is the largest lambda of an observable cusp (above it no jump: Tp* for
    ``tp``, zeta* for ``zeta``); ``grazing_value`` the grazing envelope lambda_g (above it the
    response is linear at every frequency of the range) with its frequency ``grazing_w``;
    ``back_grazing_value`` the largest lambda at which a stable orbit of the continued
    back-grazing curves still touches the back flank (the top of the curve: above it no
    double-sided impacts on those orbits), at ``back_grazing_w``.
    """

    parameter: str
    mode: str
    case: LoadCase
    w_min: float
    w_max: float
    curves: list = field(default_factory=list)
    cusps: list = field(default_factory=list)
    grazing_value: float = math.nan
    grazing_w: float = math.nan
    notes: list = field(default_factory=list)
    back_grazing_value: float = math.nan
    back_grazing_w: float = math.nan

    @property
    def critical(self) -> float:
        vals = [c.value for c in self.cusps if c.observable]
        return max(vals) if vals else math.nan

    @property
    def critical_w(self) -> float:
        obs = [c for c in self.cusps if c.observable]
        return max(obs, key=lambda c: c.value).w if obs else math.nan

    def of_kind(self, kind: str) -> list:
        return [c for c in self.curves if c.kind == kind]

    @property
    def grazing(self) -> list:
        return self.of_kind("grazing")

    @property
    def folds(self) -> list:
        return self.of_kind("fold")

    @property
    def period_doublings(self) -> list:
        return self.of_kind("period_doubling")

    @property
    def back_grazing(self) -> list:
        return self.of_kind("back_grazing")

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "mode": self.mode, "case": self.case.to_dict(),
                "w_min": float(self.w_min), "w_max": float(self.w_max),
                "critical": json_number(self.critical), "critical_w": json_number(self.critical_w),
                "grazing_value": json_number(self.grazing_value), "grazing_w": json_number(self.grazing_w),
                "back_grazing_value": json_number(self.back_grazing_value),
                "back_grazing_w": json_number(self.back_grazing_w),
                "cusps": [c.to_dict() for c in self.cusps],
                "curves": [c.to_dict() for c in self.curves], "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> "BoundaryCurves":
        return cls(parameter=d["parameter"], mode=d["mode"], case=LoadCase.from_dict(d["case"]),
                   w_min=d["w_min"], w_max=d["w_max"], curves=[BoundaryCurve.from_dict(c) for c in d["curves"]],
                   cusps=[Cusp(**c) for c in d["cusps"]], grazing_value=number_or_nan(d["grazing_value"]),
                   grazing_w=number_or_nan(d["grazing_w"]), notes=list(d.get("notes", [])),
                   back_grazing_value=number_or_nan(d.get("back_grazing_value")),
                   back_grazing_w=number_or_nan(d.get("back_grazing_w")))

    def to_dataset(self):
        """xarray Dataset: the points of all curves along ``point`` (``curve`` index, kind and
        label per point) and the cusps along ``cusp``; the scalars as attributes."""

        rows = {"curve": [], "kind": [], "w": [], "value": [], "label": [], "p0": [], "v0": []}
        for i, c in enumerate(self.curves):
            n = len(c.w)
            rows["curve"] += [i] * n
            rows["kind"] += [c.kind] * n
            rows["w"] += list(map(float, c.w))
            rows["value"] += list(map(float, c.value))
            rows["label"] += list(c.label)
            rows["p0"] += list(map(float, c.p0)) if c.p0 is not None else [math.nan] * n
            rows["v0"] += list(map(float, c.v0)) if c.v0 is not None else [math.nan] * n
        ds = xr.Dataset(
            {"curve": ("point", np.array(rows["curve"], "int32")),
             "kind": ("point", np.array(rows["kind"], dtype=str)),
             "w": ("point", np.array(rows["w"]), {"long_name": "Mesh frequency w"}),
             "value": ("point", np.array(rows["value"]), {"long_name": f"Parameter {self.parameter}"}),
             "label": ("point", np.array(rows["label"], dtype=str)),
             "p0": ("point", np.array(rows["p0"])), "v0": ("point", np.array(rows["v0"])),
             "cusp_w": ("cusp", np.array([c.w for c in self.cusps], float)),
             "cusp_value": ("cusp", np.array([c.value for c in self.cusps], float)),
             "cusp_observable": ("cusp", np.array([c.observable for c in self.cusps], "int8")),
             "curve_stop_reason": ("curve_index", np.array([c.stop_reason for c in self.curves], dtype=str))})
        ds.attrs.update({"title": "hypoid exact boundary curves", "parameter": self.parameter,
                         "mode": self.mode, "w_min": float(self.w_min), "w_max": float(self.w_max),
                         "critical": float(self.critical), "critical_w": float(self.critical_w),
                         "grazing_value": float(self.grazing_value), "grazing_w": float(self.grazing_w),
                         "back_grazing_value": float(self.back_grazing_value),
                         "back_grazing_w": float(self.back_grazing_w),
                         "case_json": json.dumps(self.case.to_dict()), "notes": "; ".join(self.notes)})
        return ds

    def save(self, path) -> None:
        """Write ``.json`` (:meth:`to_dict`) or ``.nc`` (:meth:`to_dataset`)."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".json":
            path.write_text(json.dumps(self.to_dict()) + "\n")
        elif suffix == ".nc":
            self.to_dataset().to_netcdf(path)
        else:
            raise ValidationError("path", f"unknown file type {path.suffix!r}; use .json or .nc")

    @classmethod
    def load(cls, path) -> "BoundaryCurves":
        """Read a file written by :meth:`save`."""
        path = Path(path)
        if path.suffix.lower() == ".json":
            return cls.from_dict(json.loads(path.read_text()))
        if path.suffix.lower() == ".nc":

            with xr.open_dataset(path) as ds:
                ds = ds.load()
            curves = []
            for i in range(ds.sizes.get("curve_index", 0)):
                sel = ds["curve"].values == i
                kind = str(ds["kind"].values[sel][0]) if sel.any() else ""
                p0 = ds["p0"].values[sel]
                has = kind != "grazing"
                curves.append(BoundaryCurve(kind=kind, parameter=ds.attrs["parameter"], w=ds["w"].values[sel],
                                            value=ds["value"].values[sel], label=[str(x) for x in ds["label"].values[sel]],
                                            p0=p0 if has else None, v0=ds["v0"].values[sel] if has else None,
                                            stop_reason=str(ds["curve_stop_reason"].values[i])))
            cusps = [Cusp(w=float(a), value=float(b), p0=math.nan, v0=math.nan, observable=bool(c))
                     for a, b, c in zip(ds["cusp_w"].values, ds["cusp_value"].values, ds["cusp_observable"].values)]
            notes = [n for n in ds.attrs.get("notes", "").split("; ") if n]
            return cls(parameter=ds.attrs["parameter"], mode=ds.attrs["mode"],
                       case=LoadCase.from_dict(json.loads(ds.attrs["case_json"])), w_min=ds.attrs["w_min"],
                       w_max=ds.attrs["w_max"], curves=curves, cusps=cusps,
                       grazing_value=float(ds.attrs["grazing_value"]), grazing_w=float(ds.attrs["grazing_w"]),
                       back_grazing_value=float(ds.attrs.get("back_grazing_value", math.nan)),
                       back_grazing_w=float(ds.attrs.get("back_grazing_w", math.nan)),
                       notes=notes)
        raise ValidationError("path", f"unknown file type {path.suffix!r}; use .json or .nc")

    def summary(self) -> str:
        """A few lines: the critical value, the grazing value and each curve."""
        name = self.parameter
        lines = [f"exact boundary in {name} ({self.mode} mesh) over w = {self.w_min:g}..{self.w_max:g}"]
        if math.isfinite(self.critical):
            lines.append(f"  jumps end at {name}* = {self.critical:.6g} (cusp at w = {self.critical_w:.6g})")
        else:
            lines.append(f"  no cusp located: {name}* not determined in range")
        if math.isfinite(self.grazing_value):
            lines.append(f"  linear at every frequency above {name}_g = {self.grazing_value:.6g} "
                         f"(grazing at w = {self.grazing_w:.6g})")
        if math.isfinite(self.back_grazing_value):
            lines.append(f"  back-side contact (double-sided impacts) only below {name}_b = "
                         f"{self.back_grazing_value:.6g} (touching at w = {self.back_grazing_w:.6g})")
        for c in self.curves:
            lines.append(f"  {c.kind:16s} {len(c.w):4d} points, w {np.min(c.w):.4f}..{np.max(c.w):.4f}, "
                         f"{name} {np.min(c.value):.4f}..{np.max(c.value):.4f} ({c.stop_reason})")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def json_number(x):
    return None if x is None or not math.isfinite(x) else float(x)


def number_or_nan(x):
    return math.nan if x is None else float(x)
