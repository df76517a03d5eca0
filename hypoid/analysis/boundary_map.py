"""The jump/linear boundary: maps over (Tp, zeta) and (w, Tp), and the critical load Tp*.

Every map cell is one independent up/down sweep (plus, for the boundary map, jump detection
with refinement), so maps are embarrassingly parallel.  The work is split in two on purpose:

* a *task* -- :func:`boundary_cell` or :func:`regime_cell` -- takes one :class:`LoadCase` and
  returns a small dict of plain numbers and arrays (cheap to pickle, so it can run anywhere);
* a *runner* -- :func:`run_local` -- applies a task to a list of cases and returns the results in
  order.  The local runner uses threads: the numba kernels release the GIL, so threads use all
  cores without copying the cases into processes.  Another backend (e.g. dask) only needs a
  function with the same signature, ``runner(cases, task, progress=None, max_workers=None)``.

:func:`boundary_map` (and :func:`hypoid.analysis.operating_map.regime_map`) build the cases (Tp between Table 2 rows uses the
interpolated mesh parameters of :meth:`LoadCase.from_table`), call the runner and assemble an
:class:`xarray.Dataset` that saves to netCDF.
"""
from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor, as_completed
from datetime import datetime, timezone
from functools import partial
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from hypoid._version import __version__
from hypoid.analysis.jumps import find_jumps
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError, finite_values
from hypoid.numerics.impact import ImpactType
from hypoid.solve.settings import SolverSettings, resolve_settings
from hypoid.solve.sweep import check_frequencies, frequency_grid, sweep

#: Cells a map may ask for (each is a full up/down sweep).
MAX_CELLS = 20_000
BRANCH_CODES = {"up": 0, "down": 1}
KIND_CODES = {"softening": 0, "hardening": 1}

Runner = Callable[..., list]


# -- tasks (one case each) ------------------------------------------------------------------------
def boundary_cell(case: LoadCase, frequencies: np.ndarray, settings: SolverSettings,
                  refine: bool = True, tol: float = 1e-3) -> dict:
    """Sweep one case up and down, detect its jumps and summarise it for the boundary map."""
    result = sweep(case, frequencies, direction="both", settings=settings, parallel=False)
    ana = find_jumps(result, refine=refine, tol=tol, parallel=False)  # the cells fill the cores
    ds = result.dataset
    return {
        "tp": float(case.tp), "zeta": float(case.zeta), "fs": ana.fs,
        "n_jumps": ana.n_jumps, "n_jumps_up": len(ana.on_branch("up")),
        "n_jumps_down": len(ana.on_branch("down")),
        "max_std": ana.max_std, "max_std_over_fs": ana.max_std_over_fs,
        "criterion_jump": ana.criterion_jump, "contact_loss": ana.contact_loss,
        "criterion_agrees": ana.criterion_agrees, "n_hysteresis": len(ana.hysteresis),
        "worst_impact": int(ds["impact"].max()),
        "not_converged": int((ds["status"] != 0).sum()),
        "jump_w": [j.w for j in ana.jumps],
        "jump_branch": [BRANCH_CODES[j.branch] for j in ana.jumps],
        "jump_kind": [KIND_CODES[j.kind] for j in ana.jumps],
    }


def regime_cell(case: LoadCase, frequencies: np.ndarray, settings: SolverSettings) -> dict:
    """Sweep one case up and down and keep the impact type and amplitude per branch point."""
    result = sweep(case, frequencies, direction="both", settings=settings, parallel=False)
    ds = result.dataset
    return {"tp": float(case.tp), "zeta": float(case.zeta), "fs": result.fs,
            "impact": ds["impact"].values.astype("int8"), "fd_std": ds["fd_std"].values,
            "status": ds["status"].values.astype("int8")}


# -- runners --------------------------------------------------------------------------------------
def imap_local(task: Callable, items: Sequence, max_workers: int | None = None):
    """``(index, task(items[index]))`` as each finishes, on the local cores (threads).  Closing the
    generator early drops what is still queued (running tasks finish, unseen)."""
    items = list(items)
    workers = max(1, min(max_workers or os.cpu_count() or 1, len(items) or 1))
    ex = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="hypoid-row")
    try:
        futures = {ex.submit(task, c): i for i, c in enumerate(items)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        ex.shutdown(wait=False, cancel_futures=True)


def run_local(cases: Sequence[LoadCase], task: Callable[[LoadCase], dict], progress: Callable[[int], None] | None = None,
              max_workers: int | None = None) -> list[dict]:
    """Apply ``task`` to every case on the local cores (threads); results in input order."""
    cases = list(cases)
    out: list = [None] * len(cases)
    for i, res in imap_local(task, cases, max_workers):
        out[i] = res
        if progress is not None:
            progress(1)
    return out


# -- maps -----------------------------------------------------------------------------------------
def _grid(name: str, values) -> np.ndarray:
    return np.sort(finite_values(values, name, distinct=True))


def _frequencies(frequencies) -> np.ndarray:
    # The sweep's own check (sorted, unique, positive), so the map's frequency axis is the sweeps'.
    return frequency_grid() if frequencies is None else check_frequencies(frequencies)


def _cases(tps: np.ndarray, zetas: np.ndarray, extrapolate: bool, table) -> list[LoadCase]:
    if tps.size * zetas.size > MAX_CELLS:
        raise ValidationError("tp", f"{tps.size * zetas.size} cells requested; at most {MAX_CELLS}")
    # One table lookup per Tp (interpolated mesh parameters), then the damping varied.
    base = [LoadCase.from_table(tp, extrapolate=extrapolate, table=table) for tp in tps]
    return [b.copy(zeta=float(z)) for b in base for z in zetas]


def _common_attrs(kind: str, frequencies: np.ndarray, settings: SolverSettings) -> dict:

    return {"title": f"hypoid {kind} map", "hypoid_version": __version__,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "w_min": float(frequencies[0]), "w_max": float(frequencies[-1]), "n_frequencies": int(frequencies.size),
            "settings_json": json.dumps(settings.to_dict())}


def boundary_map(tp, zeta, frequencies=None, settings: SolverSettings | None = None, *, refine: bool = True,
                 tol: float = 1e-3, runner: Runner = run_local, progress=None, max_workers: int | None = None,
                 extrapolate: bool = False, table=None) -> xr.Dataset:
    """Jump count, max STD / Fs, worst impact and located jumps per (Tp, zeta) cell, and Tp*.

    Dimensions ``tp``, ``zeta`` and ``jump`` (the located jumps of a cell, padded with NaN /
    -1); per ``zeta`` the critical-load estimate (:func:`critical_load`).
    """
    tps, zetas = _grid("tp", tp), _grid("zeta", zeta)
    w = _frequencies(frequencies)
    settings = resolve_settings(settings)
    cases = _cases(tps, zetas, extrapolate, table)
    cells = runner(cases, partial(boundary_cell, frequencies=w, settings=settings, refine=refine, tol=tol),
                   progress=progress, max_workers=max_workers)
    shape = (tps.size, zetas.size)
    n_slots = max([len(c["jump_w"]) for c in cells] + [1])

    def field(name, dtype):
        return np.array([c[name] for c in cells], dtype=dtype).reshape(shape)

    def slots(name, fill, dtype):
        a = np.full((len(cells), n_slots), fill, dtype=dtype)
        for i, c in enumerate(cells):
            a[i, :len(c[name])] = c[name]
        return a.reshape(shape + (n_slots,))

    dims = ("tp", "zeta")
    ds = xr.Dataset(
        {
            "n_jumps": (dims, field("n_jumps", "int16"), {"long_name": "Jumps per sweep direction (max of up, down)"}),
            "n_jumps_up": (dims, field("n_jumps_up", "int16"), {"long_name": "Jumps on the up branch"}),
            "n_jumps_down": (dims, field("n_jumps_down", "int16"), {"long_name": "Jumps on the down branch"}),
            "max_std": (dims, field("max_std", float), {"long_name": "Max Fd STD over both branches"}),
            "fs": (dims, field("fs", float), {"long_name": "Mean mesh force Fs = (1 + eta) Tp"}),
            "max_std_over_fs": (dims, field("max_std_over_fs", float), {"long_name": "Max Fd STD / Fs"}),
            "criterion_jump": (dims, field("criterion_jump", "int8"), {"long_name": "1 if max STD > Fs (paper's criterion)"}),
            "contact_loss": (dims, field("contact_loss", "int8"), {"long_name": "1 if some Fd trough <= 0"}),
            "criterion_agrees": (dims, field("criterion_agrees", "int8"),
                                 {"long_name": "1 if the STD > Fs criterion agrees with detected jumps"}),
            "n_hysteresis": (dims, field("n_hysteresis", "int16"), {"long_name": "Hysteresis intervals"}),
            "worst_impact": (dims, field("worst_impact", "int8"),
                             {"long_name": "Most severe impact type seen (codes ordered N1 < N2 < N3 < S1 < S2 < D)",
                              "flag_values": np.arange(7, dtype="int8"),
                              "flag_meanings": " ".join(t.name for t in ImpactType)}),
            "not_converged": (dims, field("not_converged", "int16"), {"long_name": "Points not converged / diverged"}),
            "jump_w": (dims + ("jump",), slots("jump_w", np.nan, float),
                       {"long_name": "Jump frequencies (located if refined), NaN padded"}),
            "jump_branch": (dims + ("jump",), slots("jump_branch", -1, "int8"),
                            {"long_name": "Branch of each jump", "flag_values": np.array([-1, 0, 1], "int8"),
                             "flag_meanings": "none up down"}),
            "jump_kind": (dims + ("jump",), slots("jump_kind", -1, "int8"),
                          {"long_name": "Kind of each jump", "flag_values": np.array([-1, 0, 1], "int8"),
                           "flag_meanings": "none softening hardening"}),
        },
        coords={"tp": ("tp", tps, {"long_name": "Dimensionless load Tp"}),
                "zeta": ("zeta", zetas, {"long_name": "Mesh damping ratio"}),
                "jump": np.arange(n_slots)},
    )
    ds.attrs.update(_common_attrs("boundary", w, settings), refine=int(bool(refine)), tol=float(tol))
    return ds.merge(critical_load(ds))


def critical_load(boundary: xr.Dataset) -> xr.Dataset:
    """Tp* per zeta: the load above which no jump occurs, bracketed by the map's Tp grid.

    ``tp_star_lo`` is the largest Tp with a jump, ``tp_star_hi`` the next Tp of the grid (no
    jump there or at any larger Tp), ``tp_star`` their midpoint.  NaN where the map does not
    bracket it (no jump at all: ``tp_star_hi`` = smallest Tp; jumps up to the largest Tp:
    ``tp_star_lo`` = largest Tp).  ``tp_star_criterion`` is where max STD / Fs falls through 1
    (linear interpolation, last crossing), the paper's criterion for comparison.
    """
    tps = boundary["tp"].values
    zetas = boundary["zeta"].values
    lo = np.full(zetas.size, np.nan)
    hi = np.full(zetas.size, np.nan)
    crit = np.full(zetas.size, np.nan)
    for k in range(zetas.size):
        has = boundary["n_jumps"].values[:, k] > 0
        if has.any():
            i = int(np.nonzero(has)[0].max())
            lo[k] = tps[i]
            hi[k] = tps[i + 1] if i + 1 < tps.size else np.nan
        else:
            hi[k] = tps[0]
        r = boundary["max_std_over_fs"].values[:, k]
        above = np.nonzero(r > 1.0)[0]
        if above.size and above.max() + 1 < tps.size:
            i = int(above.max())
            crit[k] = tps[i] + (r[i] - 1.0) / (r[i] - r[i + 1]) * (tps[i + 1] - tps[i])
    star = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), np.nan)
    return xr.Dataset({
        "tp_star": ("zeta", star, {"long_name": "Critical load Tp* (midpoint of its bracket)"}),
        "tp_star_lo": ("zeta", lo, {"long_name": "Largest Tp of the map with a jump"}),
        "tp_star_hi": ("zeta", hi, {"long_name": "Smallest Tp of the map above which no jump occurs"}),
        "tp_star_criterion": ("zeta", crit, {"long_name": "Tp where max STD / Fs falls through 1"}),
    }, coords={"zeta": zetas})


def refine_critical_load(zeta: float, lo: float, hi: float, frequencies=None, settings: SolverSettings | None = None,
                         *, tol_tp: float = 0.01, refine: bool = True, tol: float = 1e-3, extrapolate: bool = False,
                         table=None) -> tuple[float, float]:
    """Narrow a Tp* bracket by bisection on Tp: ``lo`` must show a jump, ``hi`` none.

    Assumes a single crossing inside the bracket (as the maps show for Table 2's range).
    Near Tp* the jumps shrink continuously towards zero size, so the result is Tp* at the
    detection resolution (``find_jumps``'s ``min_jump`` and ``tol``).  Returns ``(lo, hi)``
    with ``hi - lo <= tol_tp``.
    """
    w = _frequencies(frequencies)
    settings = resolve_settings(settings)
    if not (math.isfinite(tol_tp) and tol_tp > 0):
        raise ValidationError("tol_tp", f"must be > 0, got {tol_tp}")
    if not lo < hi:
        raise ValidationError("lo", f"bracket ({lo}, {hi}) is empty")

    def has_jump(tp):
        case = LoadCase.from_table(tp, zeta=zeta, extrapolate=extrapolate, table=table)
        return boundary_cell(case, w, settings, refine=refine, tol=tol)["n_jumps"] > 0

    while hi - lo > tol_tp:
        mid = round(0.5 * (lo + hi), 12)
        if has_jump(mid):
            lo = mid
        else:
            hi = mid
    return float(lo), float(hi)


def add_refined_critical_load(boundary: xr.Dataset, frequencies=None, settings: SolverSettings | None = None, *,
                              tol_tp: float = 0.01, extrapolate: bool = False, table=None) -> xr.Dataset:
    """The map with ``tp_star_refined_lo/hi`` per zeta: each bracketed Tp* narrowed by bisection."""
    lo_out = boundary["tp_star_lo"].values.copy()
    hi_out = boundary["tp_star_hi"].values.copy()
    refine = bool(boundary.attrs.get("refine", 1))
    tol = float(boundary.attrs.get("tol", 1e-3))
    for k, z in enumerate(boundary["zeta"].values):
        if np.isfinite(lo_out[k]) and np.isfinite(hi_out[k]):
            lo_out[k], hi_out[k] = refine_critical_load(float(z), lo_out[k], hi_out[k], frequencies, settings,
                                                        tol_tp=tol_tp, refine=refine, tol=tol,
                                                        extrapolate=extrapolate, table=table)
    out = boundary.copy()
    out["tp_star_refined_lo"] = ("zeta", lo_out, {"long_name": "Tp* bracket by bisection on Tp: largest Tp with a jump"})
    out["tp_star_refined_hi"] = ("zeta", hi_out, {"long_name": "Tp* bracket by bisection on Tp: smallest Tp without"})
    out.attrs["tp_star_tol"] = float(tol_tp)
    return out


__all__ = ["add_refined_critical_load", "boundary_cell", "boundary_map", "critical_load", "imap_local", "refine_critical_load",
           "regime_cell", "run_local"]
