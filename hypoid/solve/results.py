"""Sweep and simulation results: labelled data (xarray), files, tables, physical units."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from hypoid._version import __version__
from hypoid.model.case import LoadCase
from hypoid.model.display import physical_dataset, physical_name, resolve_units
from hypoid.model.errors import ValidationError
from hypoid.numerics.solver_layout import STATUS_DIVERGED, STATUS_NOT_CONVERGED, STAT_NAMES
from hypoid.numerics.impact import ImpactType
from hypoid.numerics.tangent import MOTION_NAMES
from hypoid.solve.settings import SolverSettings

DIRECTIONS = ("up", "down")
CSV_COLUMNS = ["direction", "frequency", "fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max",
               "impact", "period", "motion", "lyapunov"]
#: Points (frequencies x branches) a single sweep may ask for.
MAX_SWEEP_POINTS = 200_000
#: Progress: a branch reports after its first PROGRESS_CHUNK points, then after chunks sized from
#: its speed so far to take about PROGRESS_SECONDS each (at least PROGRESS_CHUNK points).  A
#: chunk's end is a return from the kernel, which must take the GIL back: on a busy server (the
#: dashboard's other threads running Python) each costs up to the interpreter's switch interval,
#: so a fast sweep reports twice a branch, a slow one about every PROGRESS_SECONDS.
PROGRESS_CHUNK = 24
PROGRESS_SECONDS = 0.1

_INT_VARS = {"impact": "int8", "period": "int16", "transient_periods": "int32", "converged": "int8",
             "status": "int8", "motion": "int8"}
_VAR_ATTRS = {
    "fd_std": ("Dynamic mesh force, standard deviation over the steady window", "–"),
    "fd_mean": ("Dynamic mesh force, time average over the steady window", "–"),
    "fd_min": ("Dynamic mesh force, minimum (trough)", "–"),
    "fd_max": ("Dynamic mesh force, maximum (peak)", "–"),
    "p_min": ("Relative displacement p, minimum", "half backlash b"),
    "p_max": ("Relative displacement p, maximum", "half backlash b"),
    "impact": ("Tooth impact type code (see flag_meanings)", "1"),
    "period": ("Detected period in mesh cycles (0: not periodic / not converged)", "mesh cycles"),
    "transient_periods": ("Transient mesh periods integrated before the steady window", "mesh cycles"),
    "converged": ("1 if the stroboscopic steady-state test passed", "1"),
    "lfd_mean": ("Time average of L(t) Fd(t); equals Fs exactly at a periodic steady state", "–"),
    "status": ("0 ok, 1 not converged, 2 diverged", "1"),
    "switches_per_period": ("Contact switches (p = ±1 crossings) per mesh period", "1/period"),
    "residual": ("Relative stroboscopic change over the last period", "–"),
    "lyapunov": ("Largest Lyapunov exponent of the RK4 period map (periodic: ln|mu_max| / (m T) of the "
                 "orbit's monodromy; else renormalised tangent dynamics over the last periods)",
                 "1 / dimensionless time"),
    "lyapunov_error": ("Uncertainty of the Lyapunov exponent: largest difference of the estimates over "
                       "either half of the tangent window from the whole window's (0 at a periodic orbit)",
                       "1 / dimensionless time"),
    "motion": ("Kind of motion (see flag_meanings): periodic, quasi-periodic, chaotic (settled exponent "
               "above lyapunov_tol), diverged, not converged (the exponent has not settled)", "1"),
    "end_p": ("p at the end of the last steady period (continuation state)", "half backlash b"),
    "end_v": ("p' at the end of the last steady period (continuation state)", "–"),
}
#: Per-point stroboscopic samples (dimension ``sample``): the bifurcation diagram's data.
SAMPLE_VARS = {
    "sample_p": ("p at t = kT over the last K periods of the steady window (stroboscopic samples)",
                 "half backlash b"),
    "sample_v": ("p' at t = kT over the last K periods of the steady window (stroboscopic samples)", "–"),
}


def csv_columns(units=None) -> list[str]:
    """The CSV columns of a sweep in ``units`` (a :class:`~hypoid.model.display.DisplayUnits`):
    :data:`CSV_COLUMNS`, physical ones renamed by unit and the frequency also in Hz and rpm."""

    if units is None or not units.is_physical:
        return list(CSV_COLUMNS)
    cols = [physical_name(c, units) for c in CSV_COLUMNS]
    return cols[:2] + ["mesh_hz", "pinion_rpm"] + cols[2:]


def _version() -> str:

    return __version__



def _json_scalar(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _dataset_from_json(doc: dict) -> xr.Dataset:
    """A sweep dataset from its JSON: xarray's dict form, or the per-branch layout of hypoid 0.1."""
    if "data_vars" in doc:
        ds = xr.Dataset.from_dict(doc)
        for name, var in doc["data_vars"].items():  # from_dict leaves the dtypes to the lists' types
            if "dtype" in var:
                ds[name] = ds[name].astype(var["dtype"])
        return ds
    dirs = list(doc["branches"])
    data = {k: (("direction", "frequency"), np.array([doc["branches"][d][k] for d in dirs]))
            for k in doc["branches"][dirs[0]]}
    ds = xr.Dataset(data, coords={"direction": dirs, "frequency": doc["frequency"]})
    ds.attrs.update(doc["attrs"])
    return ds


@dataclass
class SweepResult:
    """Up and/or down branches of a frequency sweep, backed by an :class:`xarray.Dataset`."""

    dataset: xr.Dataset

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, case: LoadCase, settings: SolverSettings, frequencies: np.ndarray,
                    branches: dict[str, tuple[np.ndarray, ...]]) -> "SweepResult":
        """From per-direction ``(stats, end states[, samples[n, K, 2]])`` kernel arrays.

        Built from :class:`xarray.Variable` objects that carry their attributes (~1 ms; setting
        them afterwards through ``ds[name].attrs`` built a DataArray per variable, ~3 ms of a
        sweep that is ~30 ms in all)."""
        dirs = [d for d in DIRECTIONS if d in branches]
        dims = ("direction", "frequency")

        def var(name, dims_, arr, extra=None):
            long_name, units = {**_VAR_ATTRS, **SAMPLE_VARS}[name]
            return xr.Variable(dims_, arr, {"long_name": long_name, "units": units, **(extra or {})})

        flags = {"impact": {"flag_values": np.arange(7, dtype="int8"),
                            "flag_meanings": " ".join(t.name for t in ImpactType)},
                 "motion": {"flag_values": np.arange(len(MOTION_NAMES), dtype="int8"),
                            "flag_meanings": " ".join(MOTION_NAMES)}}
        data = {}
        for j, name in enumerate(STAT_NAMES):
            arr = np.stack([branches[d][0][:, j] for d in dirs])
            if name in _INT_VARS:
                arr = np.where(np.isfinite(arr), arr, 0).astype(_INT_VARS[name])
            data[name] = var(name, dims, arr, flags.get(name))
        data["end_p"] = var("end_p", dims, np.stack([branches[d][1][:, 0] for d in dirs]))
        data["end_v"] = var("end_v", dims, np.stack([branches[d][1][:, 1] for d in dirs]))
        n_samples = min(branches[d][2].shape[1] if len(branches[d]) > 2 else 0 for d in dirs)
        coords = {"direction": ("direction", list(dirs)),
                  "frequency": ("frequency", frequencies,
                                {"long_name": "Dimensionless mesh frequency ω/ωn", "units": "–"})}
        if n_samples:
            for j, name in enumerate(SAMPLE_VARS):
                data[name] = var(name, dims + ("sample",),
                                 np.stack([branches[d][2][:, -n_samples:, j] for d in dirs]))
            coords["sample"] = ("sample", np.arange(n_samples - 1, -1, -1, dtype="int32") * -1, {
                "long_name": "Mesh period of the sample relative to the end of the steady window "
                             "(0: the end state; a period-m orbit repeats every m samples)",
                "units": "mesh cycles"})
        ds = xr.Dataset(data, coords=coords)
        ds.attrs.update(
            title="hypoid frequency sweep",
            hypoid_version=_version(),
            created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
            case_json=json.dumps(case.to_dict()),
            settings_json=json.dumps(settings.to_dict()),
            tp=case.tp, zeta=case.zeta, eta=case.mesh.eta, fs=case.fs,
            method=settings.method, steps_per_period=settings.steps_per_period,
            steady_tol=settings.steady_tol,
            sweep_order="up: increasing frequency, down: decreasing; each point starts from the "
                        "previous point's end state, the first from the static deflection",
        )
        return cls(ds)

    # -- accessors ---------------------------------------------------------------------------
    def to_dataset(self) -> xr.Dataset:
        return self.dataset

    # read from the variables, not ``dataset[name]``: a DataArray built per call costs ~0.5 ms,
    # and the dashboard's slider step asks for these ~150 times
    @property
    def frequency(self) -> np.ndarray:
        return self.dataset.variables["frequency"].values

    @property
    def directions(self) -> list[str]:
        memo = self._memo()
        if "directions" not in memo:
            memo["directions"] = [str(d) for d in self.dataset.variables["direction"].values]
        return memo["directions"]

    @property
    def case(self) -> LoadCase:
        return LoadCase.from_dict(json.loads(self.dataset.attrs["case_json"]))

    @property
    def settings(self) -> SolverSettings:
        return SolverSettings(**json.loads(self.dataset.attrs["settings_json"]))

    @property
    def fs(self) -> float:
        return float(self.dataset.attrs["fs"])

    def _memo(self) -> dict:
        """What is kept for this ``dataset`` object (branch selections, the directions): a new
        dataset starts afresh; never pickled."""
        held = self.__dict__.get("_memo_of")
        if held is None or held[0] is not self.dataset:
            held = self.__dict__["_memo_of"] = (self.dataset, {})
        return held[1]

    def branch(self, direction: str) -> xr.Dataset:
        """One direction's points.  The selection is kept for this ``dataset`` object (a slider
        step of the dashboard asks for each branch a dozen times, at ~1.5 ms a selection), so
        treat it as read-only."""
        views = self._memo()
        key = ("branch", direction)
        if key not in views:
            if direction not in self.directions:
                raise ValidationError("direction", f"this sweep has no {direction!r} branch (has {self.directions})")
            views[key] = self.dataset.sel(direction=direction)
        return views[key]

    def __getstate__(self) -> dict:  # the kept selections are not sent along (dask, pickle)
        return {k: v for k, v in self.__dict__.items() if k != "_memo_of"}

    def values(self, name: str, direction: str) -> np.ndarray:
        """``branch(direction)[name].values`` as a numpy view of the variable, without a
        DataArray built per call (the spectra ask per column on the dashboard's event loop)."""
        if direction not in self.directions:
            self.branch(direction)  # its error names the branches there are
        var = self.dataset.variables[name]
        return np.take(var.values, self.directions.index(direction), axis=var.dims.index("direction"))

    def impacts(self, direction: str) -> list[ImpactType]:
        return [ImpactType(int(c)) for c in self.branch(direction)["impact"].values]

    def point(self, direction: str, w: float) -> dict:
        """All recorded values at the frequency nearest ``w`` on a branch.

        Read from the dataset's variables directly (no ``sel``: the dashboard asks for points on
        its event loop, where xarray's per-variable objects cost ~5 ms a point)."""
        if direction not in self.directions:
            self.branch(direction)  # its error names the branches there are
        ds = self.dataset
        k = self.directions.index(direction)
        i = int(np.argmin(np.abs(self.frequency - w)))
        row = {}
        for name in ds.data_vars:
            var = ds.variables[name]
            if "sample" not in var.dims:
                row[name] = var.values[tuple(k if d == "direction" else i for d in var.dims)].item()
        row["frequency"] = float(self.frequency[i])
        row["impact_type"] = ImpactType(int(row["impact"]))
        return row

    def summary(self) -> dict:
        # on the arrays, not through xarray's reductions: the dashboard asks for it several
        # times per slider step (~10x cheaper; NaN-skipping like xarray's max/min/mean)
        ds = self.dataset
        impact, status = ds["impact"].values, ds["status"].values
        fd_std, fd_mean = ds["fd_std"].values, ds["fd_mean"].values
        counts = {t.name: int(np.count_nonzero(impact == t.value)) for t in ImpactType if t.value}
        max_std = float(np.nanmax(fd_std)) if np.isfinite(fd_std).any() else float("nan")
        finite_mean = fd_mean[np.isfinite(fd_mean)]
        return {
            "tp": float(ds.attrs["tp"]), "zeta": float(ds.attrs["zeta"]), "fs": self.fs,
            "points": int(fd_std.size),
            "max_std": max_std, "max_std_over_fs": max_std / self.fs,
            "mean_range": ([float(finite_mean.min()), float(finite_mean.max())] if finite_mean.size
                           else [float("nan"), float("nan")]),
            "impacts": counts,
            "not_converged": int(np.count_nonzero(status == STATUS_NOT_CONVERGED)),
            "diverged": int(np.count_nonzero(status == STATUS_DIVERGED)),
            "mean_transient_periods": float(np.nanmean(ds["transient_periods"].values)),
        }

    # -- units -------------------------------------------------------------------------------
    def to_physical(self, system=None) -> xr.Dataset:
        """The dataset with physical twins of every force (N) and displacement (µm) variable and
        coordinates ``mesh_hz``, ``pinion_rpm`` (:func:`hypoid.model.display.physical_dataset`), for a
        :class:`~hypoid.model.units.PhysicalSystem` (default: the paper's Table 1 pair at this Tp)."""

        return physical_dataset(self.dataset, self.display_units("physical", system))

    def display_units(self, units=None, system=None):
        """:class:`~hypoid.model.display.DisplayUnits` for ``units`` (see ``resolve_units``) at this Tp."""

        return resolve_units(units, system, tp=float(self.dataset.attrs["tp"]))

    def _dataset_in(self, units) -> xr.Dataset:
        u = self.display_units(units)
        return self.to_physical(u.system) if u.is_physical else self.dataset

    # -- IO ----------------------------------------------------------------------------------
    def to_frame(self, units=None) -> pd.DataFrame:
        """Rows in sweep order (up ascending, then down descending), CSV column order first.

        ``units="physical"`` (or a :class:`~hypoid.model.units.PhysicalSystem`): the CSV columns in SI
        (``mesh_hz, pinion_rpm, fd_std_N, ..., p_max_um``); the frequency column stays ω/ωn."""
        u = self.display_units(units)
        ds = self._dataset_in(u)
        frames = []
        ds = ds.drop_vars([v for v in ds.data_vars if "sample" in ds[v].dims]).drop_dims("sample", errors="ignore")
        for d in self.directions:
            df = ds.sel(direction=d).drop_vars("direction").to_dataframe().reset_index()
            df.insert(0, "direction", d)
            if d == "down":
                df = df.iloc[::-1]
            frames.append(df)
        df = pd.concat(frames, ignore_index=True)
        df["impact"] = [ImpactType(int(c)).name for c in df["impact"]]
        if "motion" in df:
            df["motion"] = [MOTION_NAMES[int(c)] for c in df["motion"]]
        first = [c for c in csv_columns(u) if c in df.columns]  # a table of hypoid < 0.3 has no motion
        rest = [c for c in df.columns if c not in first]
        return df[first + rest]

    def to_csv(self, path=None, full: bool = False, units=None) -> str | None:
        df = self.to_frame(units)
        if not full:
            df = df[[c for c in csv_columns(self.display_units(units)) if c in df.columns]]
        return df.to_csv(path, index=False, float_format="%.10g")

    def to_netcdf(self, path, units=None) -> None:
        self._dataset_in(units).to_netcdf(path)

    def to_json(self, path=None, units=None) -> str | None:
        """The dataset as JSON (xarray's dict form: ``dims``, ``coords``, ``data_vars``, ``attrs``,
        with dtypes); :meth:`load` reads it back into the same dataset."""
        doc = self._dataset_in(units).to_dict(data="list", encoding=True)
        text = json.dumps(doc, allow_nan=True, default=_json_scalar)
        if path is None:
            return text
        Path(path).write_text(text)
        return None

    def save(self, path, units=None) -> None:
        """Write by extension: .nc, .csv or .json (``units``: see :meth:`to_frame`)."""
        suffix = Path(path).suffix.lower()
        if suffix == ".nc":
            self.to_netcdf(path, units)
        elif suffix == ".csv":
            self.to_csv(path, units=units)
        elif suffix == ".json":
            self.to_json(path, units)
        else:
            raise ValidationError("output", f"unknown file type {suffix!r}; use .nc, .csv or .json")

    @classmethod
    def load(cls, path) -> "SweepResult":
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".nc":
            return cls(xr.load_dataset(path))
        if suffix == ".json":
            doc = json.loads(path.read_text())
            return cls(_dataset_from_json(doc))
        if suffix == ".csv":
            df = pd.read_csv(path)
            df["impact"] = [ImpactType[c].value for c in df["impact"]]
            if "motion" in df:
                df["motion"] = [MOTION_NAMES.index(c) for c in df["motion"]]
            ds = df.set_index(["direction", "frequency"]).to_xarray()
            return cls(ds.reindex(direction=[d for d in DIRECTIONS if d in ds["direction"].values]))
        raise ValidationError("path", f"unknown file type {suffix!r}; use .nc, .csv or .json")

    def __repr__(self):
        s = self.summary()
        return (f"SweepResult(tp={s['tp']}, zeta={s['zeta']}, {s['points']} points, "
                f"max STD/Fs={s['max_std_over_fs']:.3f}, impacts={s['impacts']})")


@dataclass
class Simulation:
    """A steady time history at one frequency: ``t, p, dp, fd`` on a uniform grid."""

    case: LoadCase
    w: float
    t: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    fd: np.ndarray
    stats: dict
    path: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def impact(self) -> ImpactType:
        return ImpactType(int(self.stats["impact"]))

    @property
    def period(self) -> int:
        return int(self.stats["period"])

    def display_units(self, units=None, system=None):
        """:class:`~hypoid.model.display.DisplayUnits` for ``units`` at this case's Tp."""

        return resolve_units(units, system, tp=self.case.tp)

    def to_frame(self, units=None) -> pd.DataFrame:
        """``t, p, dp, fd``; in physical units ``t_ms, p_um, dp_m_s, fd_N`` (``units``: as for
        :meth:`SweepResult.to_frame`)."""
        u = self.display_units(units)
        if not u.is_physical:
            return pd.DataFrame({"t": self.t, "p": self.p, "dp": self.dp, "fd": self.fd})
        return pd.DataFrame({f"{name}_{ax.suffix}": ax.to_display(x) for name, ax, x in (
            ("t", u.time, self.t), ("p", u.displacement, self.p), ("dp", u.velocity, self.dp),
            ("fd", u.force, self.fd))})

    def to_csv(self, path=None, units=None):
        return self.to_frame(units).to_csv(path, index=False, float_format="%.10g")

    def spectrum(self) -> tuple[np.ndarray, np.ndarray]:
        """One-sided amplitude spectrum of Fd over the whole periods recorded.

        Frequencies are in units of the mesh frequency (harmonic orders); amplitudes are
        peak amplitudes of each cosine component, the mean removed.
        """
        x = self.fd[:-1] - np.mean(self.fd[:-1])
        n = x.size
        amp = np.abs(np.fft.rfft(x)) * 2.0 / n
        duration = self.t[-1] - self.t[0]
        order = np.fft.rfftfreq(n, d=duration / n) * (2 * np.pi / self.w)
        return order, amp

    def summary(self, units=None) -> dict:
        """The point's numbers; in physical units also ``mesh_hz``, ``pinion_rpm`` and each
        force / displacement in SI (``fd_std_N``, ``p_max_um``, ...)."""

        out = {"w": self.w, "impact": self.impact.name, "period": self.period,
               **{k: self.stats[k] for k in ("fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max",
                                              "transient_periods", "converged")}}
        u = self.display_units(units)
        if u.is_physical:
            out.update(mesh_hz=u.frequency.to_display(self.w), pinion_rpm=u.speed.to_display(self.w))
            out.update({physical_name(k, u): u.axis(k).to_display(out[k]) for k in list(out) if u.axis(k)})
        return out
