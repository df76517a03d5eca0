"""Frequency sweeps with continuation, and steady time histories at one frequency."""
from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import pandas as pd
import xarray as xr

from . import steady as sk
from .equation import static_state
from .errors import ValidationError
from .impact import ImpactType
from .model import LoadCase
from .params import check_range
from .solver import SolverSettings, resolve_settings

DIRECTIONS = ("up", "down")
CSV_COLUMNS = ["direction", "frequency", "fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max",
               "impact", "period"]
#: Points (frequencies x branches) a single sweep may ask for.
MAX_SWEEP_POINTS = 200_000
PROGRESS_CHUNK = 24

_INT_VARS = {"impact": "int8", "period": "int16", "transient_periods": "int32", "converged": "int8",
             "status": "int8"}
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
    "end_p": ("p at the end of the last steady period (continuation state)", "half backlash b"),
    "end_v": ("p' at the end of the last steady period (continuation state)", "–"),
}


def csv_columns(units=None) -> list[str]:
    """The CSV columns of a sweep in ``units`` (a :class:`~hypoid.display.DisplayUnits`):
    :data:`CSV_COLUMNS`, physical ones renamed by unit and the frequency also in Hz and rpm."""
    from .display import physical_name

    if units is None or not units.is_physical:
        return list(CSV_COLUMNS)
    cols = [physical_name(c, units) for c in CSV_COLUMNS]
    return cols[:2] + ["mesh_hz", "pinion_rpm"] + cols[2:]


def _version() -> str:
    from . import __version__

    return __version__


def frequency_grid(w_min: float = 0.1, w_max: float = 2.5, w_step: float = 0.01) -> np.ndarray:
    """Frequencies ``w_min, w_min + w_step, ..., w_max`` (w_max included; one point if equal)."""
    w_min = check_range("w_min", w_min, 1e-3, 100.0)
    w_max = check_range("w_max", w_max, 1e-3, 100.0)
    if w_max < w_min:
        raise ValidationError("w_max", f"{w_max} is below w_min = {w_min}")
    if w_max == w_min:
        return np.array([w_min])
    w_step = check_range("w_step", w_step, 1e-6, None)
    n = int(math.floor((w_max - w_min) / w_step + 1e-9)) + 1
    if n > MAX_SWEEP_POINTS:
        raise ValidationError("w_step", f"{n} frequencies requested; at most {MAX_SWEEP_POINTS}")
    grid = np.round(w_min + w_step * np.arange(n), 12)
    if w_max - grid[-1] > 1e-9 * max(1.0, w_max):
        grid = np.append(grid, w_max)
    return grid


def _check_frequencies(frequencies) -> np.ndarray:
    try:
        w = np.asarray(frequencies, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValidationError("frequencies", "expected a sequence of numbers") from None
    if w.size == 0:
        raise ValidationError("frequencies", "empty frequency list")
    if w.size > MAX_SWEEP_POINTS:
        raise ValidationError("frequencies", f"{w.size} frequencies requested; at most {MAX_SWEEP_POINTS}")
    if not np.all(np.isfinite(w)):
        raise ValidationError("frequencies", "all frequencies must be finite")
    if np.any(w <= 0):
        raise ValidationError("frequencies", f"must be > 0, got {w[w <= 0][0]}")
    w = np.unique(w)
    return w


def _directions(direction: str) -> tuple[str, ...]:
    if direction == "both":
        return DIRECTIONS
    if direction in DIRECTIONS:
        return (direction,)
    raise ValidationError("direction", f"unknown direction {direction!r}; expected up, down or both")


def run_branch(prm: np.ndarray, frequencies: np.ndarray, x0: np.ndarray, settings_array: np.ndarray,
               progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Kernel call for one branch, in chunks when progress is reported (same result)."""
    if progress is None:
        return sk.sweep_branch(prm, frequencies, x0, settings_array)
    stats = np.empty((frequencies.size, sk.NSTAT))
    ends = np.empty((frequencies.size, 2))
    x = np.asarray(x0, float).copy()
    for lo in range(0, frequencies.size, PROGRESS_CHUNK):
        hi = min(lo + PROGRESS_CHUNK, frequencies.size)
        s, e = sk.sweep_branch(prm, frequencies[lo:hi], x, settings_array)
        stats[lo:hi], ends[lo:hi] = s, e
        last = s[-1]
        x = static_state(prm) if last[sk.ST_STATUS] == sk.STATUS_DIVERGED else e[-1].copy()
        progress(hi - lo)
    return stats, ends


@dataclass
class SweepResult:
    """Up and/or down branches of a frequency sweep, backed by an :class:`xarray.Dataset`."""

    dataset: xr.Dataset

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_arrays(cls, case: LoadCase, settings: SolverSettings, frequencies: np.ndarray,
                    branches: dict[str, tuple[np.ndarray, np.ndarray]]) -> "SweepResult":
        dirs = [d for d in DIRECTIONS if d in branches]
        data = {}
        for j, name in enumerate(sk.STAT_NAMES):
            arr = np.stack([branches[d][0][:, j] for d in dirs])
            if name in _INT_VARS:
                arr = np.where(np.isfinite(arr), arr, 0).astype(_INT_VARS[name])
            data[name] = (("direction", "frequency"), arr)
        data["end_p"] = (("direction", "frequency"), np.stack([branches[d][1][:, 0] for d in dirs]))
        data["end_v"] = (("direction", "frequency"), np.stack([branches[d][1][:, 1] for d in dirs]))
        ds = xr.Dataset(data, coords={"direction": list(dirs), "frequency": frequencies})
        for name, (long_name, units) in _VAR_ATTRS.items():
            ds[name].attrs.update(long_name=long_name, units=units)
        ds["impact"].attrs.update(flag_values=np.arange(7, dtype="int8"),
                                  flag_meanings=" ".join(t.name for t in ImpactType))
        ds["frequency"].attrs.update(long_name="Dimensionless mesh frequency ω/ωn", units="–")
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

    @property
    def frequency(self) -> np.ndarray:
        return self.dataset["frequency"].values

    @property
    def directions(self) -> list[str]:
        return [str(d) for d in self.dataset["direction"].values]

    @property
    def case(self) -> LoadCase:
        return LoadCase.from_dict(json.loads(self.dataset.attrs["case_json"]))

    @property
    def settings(self) -> SolverSettings:
        return SolverSettings(**json.loads(self.dataset.attrs["settings_json"]))

    @property
    def fs(self) -> float:
        return float(self.dataset.attrs["fs"])

    def branch(self, direction: str) -> xr.Dataset:
        if direction not in self.directions:
            raise ValidationError("direction", f"this sweep has no {direction!r} branch (has {self.directions})")
        return self.dataset.sel(direction=direction)

    def impacts(self, direction: str) -> list[ImpactType]:
        return [ImpactType(int(c)) for c in self.branch(direction)["impact"].values]

    def point(self, direction: str, w: float) -> dict:
        """All recorded values at the frequency nearest ``w`` on a branch."""
        b = self.branch(direction)
        i = int(np.argmin(np.abs(self.frequency - w)))
        row = {k: b[k].values[i].item() for k in b.data_vars}
        row["frequency"] = float(self.frequency[i])
        row["impact_type"] = ImpactType(int(row["impact"]))
        return row

    def summary(self) -> dict:
        ds = self.dataset
        counts = {t.name: int((ds["impact"] == t.value).sum()) for t in ImpactType if t.value}
        return {
            "tp": float(ds.attrs["tp"]), "zeta": float(ds.attrs["zeta"]), "fs": self.fs,
            "points": int(ds["fd_std"].size),
            "max_std": float(ds["fd_std"].max()), "max_std_over_fs": float(ds["fd_std"].max()) / self.fs,
            "mean_range": [float(ds["fd_mean"].min()), float(ds["fd_mean"].max())],
            "impacts": counts,
            "not_converged": int((ds["status"] == sk.STATUS_NOT_CONVERGED).sum()),
            "diverged": int((ds["status"] == sk.STATUS_DIVERGED).sum()),
            "mean_transient_periods": float(ds["transient_periods"].mean()),
        }

    # -- units -------------------------------------------------------------------------------
    def to_physical(self, system=None) -> xr.Dataset:
        """The dataset with physical twins of every force (N) and displacement (µm) variable and
        coordinates ``mesh_hz``, ``pinion_rpm`` (:func:`hypoid.display.physical_dataset`), for a
        :class:`~hypoid.units.PhysicalSystem` (default: the paper's Table 1 pair at this Tp)."""
        from .display import physical_dataset

        return physical_dataset(self.dataset, self.display_units("physical", system))

    def display_units(self, units=None, system=None):
        """:class:`~hypoid.display.DisplayUnits` for ``units`` (see ``resolve_units``) at this Tp."""
        from .display import resolve_units

        return resolve_units(units, system, tp=float(self.dataset.attrs["tp"]))

    def _dataset_in(self, units) -> xr.Dataset:
        u = self.display_units(units)
        return self.to_physical(u.system) if u.is_physical else self.dataset

    # -- IO ----------------------------------------------------------------------------------
    def to_frame(self, units=None) -> pd.DataFrame:
        """Rows in sweep order (up ascending, then down descending), CSV column order first.

        ``units="physical"`` (or a :class:`~hypoid.units.PhysicalSystem`): the CSV columns in SI
        (``mesh_hz, pinion_rpm, fd_std_N, ..., p_max_um``); the frequency column stays ω/ωn."""
        u = self.display_units(units)
        ds = self._dataset_in(u)
        frames = []
        for d in self.directions:
            df = ds.sel(direction=d).drop_vars("direction").to_dataframe().reset_index()
            df.insert(0, "direction", d)
            if d == "down":
                df = df.iloc[::-1]
            frames.append(df)
        df = pd.concat(frames, ignore_index=True)
        df["impact"] = [ImpactType(int(c)).name for c in df["impact"]]
        first = csv_columns(u)
        rest = [c for c in df.columns if c not in first]
        return df[first + rest]

    def to_csv(self, path=None, full: bool = False, units=None) -> str | None:
        df = self.to_frame(units)
        if not full:
            df = df[csv_columns(self.display_units(units))]
        return df.to_csv(path, index=False, float_format="%.10g")

    def to_netcdf(self, path, units=None) -> None:
        self._dataset_in(units).to_netcdf(path)

    def to_json(self, path=None, units=None) -> str | None:
        ds = self._dataset_in(units)
        doc = {
            "attrs": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in ds.attrs.items()},
            "frequency": self.frequency.tolist(),
            "coords": {str(c): ds[c].values.tolist() for c in ds.coords if c not in ds.dims},
            "branches": {d: {k: np.asarray(ds.sel(direction=d)[k].values).tolist() for k in ds.data_vars}
                         for d in self.directions},
        }
        text = json.dumps(doc, allow_nan=True)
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
            dirs = list(doc["branches"])
            data = {k: (("direction", "frequency"), np.array([doc["branches"][d][k] for d in dirs]))
                    for k in doc["branches"][dirs[0]]}
            ds = xr.Dataset(data, coords={"direction": dirs, "frequency": doc["frequency"]})
            ds.attrs.update(doc["attrs"])
            return cls(ds)
        if suffix == ".csv":
            df = pd.read_csv(path)
            df["impact"] = [ImpactType[c].value for c in df["impact"]]
            ds = df.set_index(["direction", "frequency"]).to_xarray()
            return cls(ds.reindex(direction=[d for d in DIRECTIONS if d in ds["direction"].values]))
        raise ValidationError("path", f"unknown file type {suffix!r}; use .nc, .csv or .json")

    def __repr__(self):
        s = self.summary()
        return (f"SweepResult(tp={s['tp']}, zeta={s['zeta']}, {s['points']} points, "
                f"max STD/Fs={s['max_std_over_fs']:.3f}, impacts={s['impacts']})")


def _branch_order(frequencies: np.ndarray, direction: str) -> np.ndarray:
    return frequencies if direction == "up" else frequencies[::-1].copy()


def sweep(case: LoadCase, frequencies: Sequence[float] | None = None, direction: str = "both",
          method: str | None = None, settings: SolverSettings | None = None, *,
          x0: Sequence[float] | None = None, progress: Callable[[int], None] | None = None,
          parallel: bool = True, **overrides) -> SweepResult:
    """Sweep the mesh frequency up and/or down with continuation.

    Each frequency starts from the end state of the previous one (the first from the static
    deflection, or ``x0``), so coexisting stable responses appear as different up and down
    branches.  ``frequencies`` defaults to the paper's 0.1..2.5 in steps of 0.01; ``settings`` /
    keyword overrides set the solver (:class:`~hypoid.solver.SolverSettings`).
    Up and down run concurrently (the kernels release the GIL).
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    st = resolve_settings(settings, method, **overrides)
    w = frequency_grid() if frequencies is None else _check_frequencies(frequencies)
    dirs = _directions(direction)
    prm = case.to_array()
    start = static_state(prm) if x0 is None else np.asarray(x0, dtype=float)
    if start.shape != (2,) or not np.all(np.isfinite(start)):
        raise ValidationError("x0", "expected a finite (p, p') pair")
    sa = st.to_array()
    jobs = {d: (prm, _branch_order(w, d), start, sa, progress) for d in dirs}
    if parallel and len(dirs) > 1:
        with ThreadPoolExecutor(max_workers=min(len(dirs), os.cpu_count() or 1)) as ex:
            futures = {d: ex.submit(run_branch, *args) for d, args in jobs.items()}
            raw = {d: f.result() for d, f in futures.items()}
    else:
        raw = {d: run_branch(*args) for d, args in jobs.items()}
    branches = {}
    for d, (stats, ends) in raw.items():
        if d == "down":
            stats, ends = stats[::-1], ends[::-1]
        branches[d] = (stats, ends)
    return SweepResult.from_arrays(case, st, w, branches)


def sweep_many(cases: Iterable[LoadCase], frequencies=None, direction: str = "both", method=None,
               settings=None, max_workers: int | None = None, **overrides) -> list[SweepResult]:
    """Independent sweeps of several cases, run concurrently on the local cores."""
    cases = list(cases)
    workers = max_workers or os.cpu_count() or 1
    with ThreadPoolExecutor(max_workers=workers) as ex:
        futs = [ex.submit(sweep, c, frequencies, direction, method, settings, parallel=False, **overrides)
                for c in cases]
        return [f.result() for f in futs]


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
        """:class:`~hypoid.display.DisplayUnits` for ``units`` at this case's Tp."""
        from .display import resolve_units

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
        from .display import physical_name

        out = {"w": self.w, "impact": self.impact.name, "period": self.period,
               **{k: self.stats[k] for k in ("fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max",
                                              "transient_periods", "converged")}}
        u = self.display_units(units)
        if u.is_physical:
            out.update(mesh_hz=u.frequency.to_display(self.w), pinion_rpm=u.speed.to_display(self.w))
            out.update({physical_name(k, u): u.axis(k).to_display(out[k]) for k in list(out) if u.axis(k)})
        return out


def simulate(case: LoadCase, w: float, *, from_w: float | None = None, w_step: float = 0.01,
             periods: int = 8, x0: Sequence[float] | None = None, method: str | None = None,
             settings: SolverSettings | None = None, **overrides) -> Simulation:
    """Steady response at frequency ``w`` with its time history over ``periods`` mesh periods.

    ``from_w`` reaches the branch by continuation: the frequency is swept from ``from_w`` to
    ``w`` in steps of ``w_step`` first (the paper's Figure 9 sweeps down from 1.1 to 0.9).
    ``x0`` starts from a given state instead (e.g. a sweep point's ``end_p, end_v``).
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    w = check_range("w", w, 1e-3, 100.0)
    periods = int(check_range("periods", periods, 1, 10000))
    st = resolve_settings(settings, method, **overrides)
    prm = case.to_array()
    sa = st.to_array()
    x = static_state(prm) if x0 is None else np.asarray(x0, dtype=float)
    path = np.zeros(0)
    if from_w is not None:
        from_w = check_range("from_w", from_w, 1e-3, 100.0)
        w_step = check_range("w_step", w_step, 1e-6, 10.0)
        n = int(round(abs(w - from_w) / w_step))
        path = np.linspace(from_w, w, n + 1)[:-1] if n > 0 else np.zeros(0)
        if path.size:
            stats, ends = sk.sweep_branch(prm, path, x, sa)
            x = static_state(prm) if stats[-1, sk.ST_STATUS] == sk.STATUS_DIVERGED else ends[-1].copy()
    stats, xe, rec = sk.solve_frequency(prm, w, x, sa, periods)
    sd = {name: float(v) for name, v in zip(sk.STAT_NAMES, stats)}
    sd["end_p"], sd["end_v"] = float(xe[0]), float(xe[1])
    if rec.shape[0] == 0:
        raise ValidationError("w", f"the response at w = {w} diverged; no time history to show")
    n = rec.shape[0]
    t = np.linspace(0.0, periods * 2 * np.pi / w, n)
    return Simulation(case=case, w=w, t=t, p=rec[:, 0].copy(), dp=rec[:, 1].copy(), fd=rec[:, 2].copy(),
                      stats=sd, path=path)
