"""Jumps of a frequency sweep: detect, classify and locate them; the paper's STD > Fs criterion.

A *jump* is a discontinuity of the response amplitude (Fd STD) along one sweep branch.  On a
grid every steep flank also shows a large difference between neighbouring frequencies, so the
grid alone cannot tell the two apart.  What can: shrink the step.  Along a continuous flank the
amplitude change across a bracket shrinks in proportion to the bracket width; across a jump it
does not.  :func:`find_jumps` therefore takes every grid interval whose amplitude change is
large and locally dominant as a *candidate*, re-runs the branch across it by bisection --
continuing from the branch state just before it, with halved steps, exactly as the sweep would
with a finer grid -- and keeps the candidate only if the change survives the refinement
(``D_final >= sqrt(h_final / h_0) * D_0``: it shrinks slower than the square root of the step;
a flank shrinks like the step itself, a jump hardly at all).  The bisection also locates the
jump to ``|dw| <= tol``.

Softening / hardening is judged against the resonance the jump belongs to: the jump joins a
low-amplitude state to a high-amplitude one, and the high-amplitude side lies towards that
resonance's peak.  If the high side is at the higher frequency, the jump sits on the
low-frequency side of its peak (the response bends toward lower frequency): softening.
Otherwise it is on the high-frequency side: hardening.

Hysteresis intervals are where the up and down branches differ (coexisting responses).

Locating one candidate (at its fold, or by the bisection above) is
:mod:`hypoid.analysis.jump_location`'s; this module finds the candidates, classifies and
assembles.
"""
from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from hypoid.analysis.jump_location import fold_jump, refine_jump
from hypoid.model.errors import ValidationError
from hypoid.numerics.solver_layout import STATUS_DIVERGED, STATUS_OK
from hypoid.solve.sweep import SweepResult

#: Candidate intervals: amplitude change at least this fraction of max(Fs, max STD / 10) ...
MIN_JUMP_REL = 0.02
#: ... and at least this fraction of the larger neighbouring change (locally dominant).
NEIGHBOUR_FRACTION = 0.5
#: Without refinement: a candidate counts as a jump if its change exceeds the mean neighbouring
#: change by this factor (a step-dependent heuristic; refinement is the real test).
UNREFINED_FACTOR = 3.0
#: Up and down differ (hysteresis) where |STD_up - STD_down| exceeds this fraction of the scale.
HYSTERESIS_REL = 1e-3
#: Fd trough at or below this fraction of Fs counts as contact loss (an S1 trough is 0 or, from
#: the damping force 2 zeta k p' just before separation, slightly negative).
CONTACT_EPS = 1e-9

@dataclass
class Jump:
    """One jump on one branch; frequencies in sweep order (``w_before`` is reached first)."""

    branch: str
    w_before: float
    w_after: float
    w_located: float | None
    std_before: float
    std_after: float
    kind: str
    #: Refined bracket (sweep order), width <= tol / 2; None when not refined.
    bracket: tuple[float, float] | None = None
    #: Amplitude change across the refined bracket over the change across the grid interval.
    persistence: float | None = None
    #: Amplitude change across the refined bracket (signed, sweep order); None when not refined.
    size_located: float | None = None
    impact_before: int = 0
    impact_after: int = 0

    @property
    def w(self) -> float:
        """Best estimate of the jump frequency (located, else the grid midpoint)."""
        return self.w_located if self.w_located is not None else 0.5 * (self.w_before + self.w_after)

    @property
    def size(self) -> float:
        return self.std_after - self.std_before

    def to_dict(self, units=None) -> dict:
        """The issue's JSON schema for one jump; with physical ``units`` (a
        :class:`~hypoid.model.display.DisplayUnits`) also each frequency in mesh Hz and pinion rpm
        (``w_located_hz``, ``w_located_rpm``, ...) and each STD in N (``std_after_N``)."""
        d = {"branch": self.branch, "w_before": self.w_before, "w_after": self.w_after,
             "w_located": self.w_located, "std_before": self.std_before,
             "std_after": self.std_after, "kind": self.kind}
        if units is not None and units.is_physical:
            for key in ("w_before", "w_after", "w_located"):
                w = d[key]  # w_located is None when not refined: so are its twins
                d[f"{key}_hz"] = None if w is None else units.frequency.to_display(w)
                d[f"{key}_rpm"] = None if w is None else units.speed.to_display(w)
            for key in ("std_before", "std_after"):
                d[f"{key}_N"] = units.fd_std.to_display(d[key])
        return d


@dataclass
class JumpAnalysis:
    """Jumps, hysteresis and the boundary criteria of one sweep."""

    jumps: list[Jump]
    hysteresis: list[tuple[float, float]]
    fs: float
    max_std: float
    max_std_over_fs: float
    criterion_jump: bool
    criterion_frequencies: list[float]
    contact_loss: bool
    criterion_agrees: bool
    load: float = math.nan
    zeta: float = math.nan
    refined: bool = False
    tol: float = 1e-3

    def on_branch(self, branch: str) -> list[Jump]:
        return [j for j in self.jumps if j.branch == branch]

    @property
    def n_jumps(self) -> int:
        """Jumps seen by one sweep: the larger of the per-branch counts.

        A hysteresis loop shows one jump on the up sweep and one on the down sweep; the paper
        counts it as one jump (each sweep direction sees it once), and so does this number.
        """
        return max((len(self.on_branch(b)) for b in ("up", "down")), default=0)

    def kinds(self, branch: str | None = None) -> list[str]:
        return [j.kind for j in self.jumps if branch is None or j.branch == branch]

    def to_dict(self, units=None) -> dict:
        """Exactly the issue's JSON schema.  Physical ``units`` (a
        :class:`~hypoid.model.display.DisplayUnits`) add keys, changing none: the jumps' frequencies in
        Hz and rpm and STDs in N (:meth:`Jump.to_dict`), ``fs_N``, ``max_std_N``,
        ``hysteresis_hz``, ``hysteresis_rpm``, ``units`` and the gear pair (``system``, SI).
        The ratio STD / Fs has no unit: it is the same in either."""
        d = {"load": self.load, "zeta": self.zeta, "fs": self.fs, "max_std": self.max_std,
             "criterion_jump": self.criterion_jump, "contact_loss": self.contact_loss,
             "jumps": [j.to_dict(units) for j in self.jumps],
             "hysteresis": [[lo, hi] for lo, hi in self.hysteresis]}
        if units is not None and units.is_physical:
            f, n = units.frequency.to_display, units.fd_std.to_display
            d.update(units="physical", system=units.system.to_dict(), fs_N=n(self.fs), max_std_N=n(self.max_std),
                     hysteresis_hz=[[f(lo), f(hi)] for lo, hi in self.hysteresis],
                     hysteresis_rpm=[[units.speed.to_display(lo), units.speed.to_display(hi)]
                                     for lo, hi in self.hysteresis])
        return d


# -- helpers ------------------------------------------------------------------------------------
def _branch_arrays(result: SweepResult, branch: str):
    """Frequencies, STD, status, impact and end states of a branch, in sweep order."""
    v = result.values  # numpy views, no DataArray per column
    w = result.frequency.astype(float)
    cols = [v("fd_std", branch).astype(float), v("status", branch).astype(int), v("impact", branch).astype(int),
            np.stack([v("end_p", branch), v("end_v", branch)], axis=1).astype(float)]
    if branch == "down":
        w = w[::-1]
        cols = [c[::-1] for c in cols]
    return (w, *cols)


def _kind(w_a: float, s_a: float, w_b: float, s_b: float) -> str:
    """Softening if the high-amplitude side (towards the resonance peak) is at higher w."""
    high_w = w_b if s_b > s_a else w_a
    return "softening" if high_w > min(w_a, w_b) else "hardening"


def _candidates(s: np.ndarray, status: np.ndarray, floor: float, forced: set[int]) -> list[int]:
    """Intervals i (between points i and i+1) worth testing: big and locally dominant changes.

    Vectorized (a loop over the grid's intervals cost ~2 ms a branch); the neighbouring change
    is the larger of the two neighbours' (0 beyond the ends, 0 where it is not finite)."""
    d = np.abs(np.diff(s))
    if d.size == 0:
        return []
    left = np.concatenate([[0.0], d[:-1]])
    right = np.concatenate([d[1:], [0.0]])
    nb = np.where(right > left, right, left)
    nb[~np.isfinite(nb)] = 0.0
    diverged = status == STATUS_DIVERGED
    usable = ~diverged[:-1] & ~diverged[1:] & np.isfinite(d)
    is_forced = np.zeros(d.size, dtype=bool)
    is_forced[[i for i in forced if 0 <= i < d.size]] = True
    with np.errstate(invalid="ignore"):
        keep = usable & (d >= floor) & ((d >= NEIGHBOUR_FRACTION * nb) | is_forced)
    return [int(i) for i in np.flatnonzero(keep)]


def hysteresis_mask(up: np.ndarray, down: np.ndarray, fs: float, rel: float = HYSTERESIS_REL) -> np.ndarray:
    """True where the up and down branches' Fd STD differ by more than ``rel`` of the larger of Fs
    and the largest STD of both (the hysteresis rule of the sweeps, the jumps and the maps)."""
    up, down = np.asarray(up, float), np.asarray(down, float)
    scale = max(float(fs), float(np.nanmax(np.r_[up, down]))) if up.size else float(fs)
    return np.abs(up - down) > rel * scale


def hysteresis_intervals(result: SweepResult, rel: float = HYSTERESIS_REL) -> list[tuple[float, float]]:
    """Maximal runs of grid frequencies where the up and down branches differ in STD."""
    if set(result.directions) != {"up", "down"}:
        return []
    diff = hysteresis_mask(result.values("fd_std", "up"), result.values("fd_std", "down"), result.fs, rel)
    w = result.frequency
    out = []
    i = 0
    while i < w.size:
        if diff[i]:
            j = i
            while j + 1 < w.size and diff[j + 1]:
                j += 1
            out.append((float(w[i]), float(w[j])))
            i = j + 1
        else:
            i += 1
    return out


def find_jumps(result: SweepResult, refine: bool = True, tol: float = 1e-3, *,
               min_jump: float | None = None, locate: str = "fold", parallel: bool = True) -> JumpAnalysis:
    """Detect, classify and (with ``refine``) locate the jumps of a sweep; evaluate the criteria.

    ``min_jump`` is the smallest amplitude change that counts (default ``0.02 max(Fs, max
    STD / 10)``).  With ``refine=False`` no extra integration is done and jumps are judged from
    the grid alone (a change exceeding its neighbours' mean by :data:`UNREFINED_FACTOR`) -- a
    step-dependent heuristic; ``w_located`` is then None.

    ``locate="fold"`` (default) places a jump at the fold where its pre-jump branch ends
    (:func:`fold_jump`: the sweep's orbit followed by Newton, no transient) and settles a
    steep flank the same way (the orbit followed to the next grid point is the sweep's state
    there); candidates that are neither -- the pre-jump point not converged, a flip, Newton
    lost away from a fold -- are bisected.  ``locate="bisect"`` bisects every candidate by
    re-running the branch with finer steps (the cross-check).  A fold's ``w_located`` is the
    fold itself; a bisection's is its final bracket's midpoint (within ``tol / 4`` of where a
    finer-stepped sweep leaves the branch).  The two agree to 1e-4 with a ``tol = 1e-4``
    bisection wherever the bisection's points converge; just beyond a fold they may not (the
    transient lingers near the vanished orbit for more than ``max_periods``), and there the
    bisection places the jump up to ~2e-4 late.  The up and down branches are refined on
    two threads (``parallel``; one after the other otherwise, the same jumps: a map's cells
    already fill the cores).
    """
    if locate not in ("fold", "bisect"):
        raise ValidationError("locate", f"expected 'fold' or 'bisect', got {locate!r}")
    if not isinstance(result, SweepResult):
        raise ValidationError("result", f"expected a SweepResult, got {type(result).__name__}")
    tol = float(tol)
    if not (math.isfinite(tol) and tol > 0):
        raise ValidationError("tol", f"must be a positive number, got {tol}")
    ds = result.dataset
    # A sweep read back from CSV has no attributes: no Fs, and no case to re-run for refinement.
    needed = ("fs", "case_json", "settings_json") if refine else ("fs",)
    missing = [k for k in needed if k not in ds.attrs]
    if missing:
        raise ValidationError("result", f"the sweep lacks {', '.join(missing)} (save sweeps as .nc or .json "
                                        "to analyse them later)")
    fs = result.fs
    std_all = ds["fd_std"].values
    max_std = float(np.nanmax(std_all)) if np.isfinite(std_all).any() else math.nan
    floor = MIN_JUMP_REL * max(fs, 0.1 * max_std) if min_jump is None else float(min_jump)
    w_grid = result.frequency
    hyst = hysteresis_intervals(result)

    prm = settings_array = None
    if refine:
        prm = result.case.to_array()
        settings_array = result.settings.to_array()
    arrays = {}
    for branch in result.directions:  # the xarray reads here; the kernels below on threads
        period = result.values("period", branch).astype(int)
        arrays[branch] = (*_branch_arrays(result, branch), period[::-1] if branch == "down" else period)

    def job(branch):
        return _branch_jumps(branch, *arrays[branch], hyst, floor, refine, prm, settings_array, tol, locate)

    if parallel and refine and len(arrays) > 1:  # the up and down branches' refinements are independent
        with ThreadPoolExecutor(max_workers=min(len(arrays), os.cpu_count() or 1)) as ex:
            jumps = [j for found in ex.map(job, list(arrays)) for j in found]
    else:
        jumps = [j for branch in arrays for j in job(branch)]
    jumps.sort(key=lambda j: (j.branch != "up", j.w))

    if refine:
        hyst = [_widen(lo, hi, jumps) for lo, hi in hyst]
        step = float(np.min(np.diff(w_grid))) if w_grid.size > 1 else 0.0
        hyst = sorted(hyst + _sub_grid_loops(jumps, hyst, step, tol))
    crit_w = sorted({float(x) for x in w_grid[np.any(std_all > fs, axis=0)]})
    fd_min = ds["fd_min"].values
    contact_loss = bool(np.any(fd_min[np.isfinite(fd_min)] <= CONTACT_EPS * max(1.0, fs)))
    criterion_jump = bool(max_std > fs)
    return JumpAnalysis(
        jumps=jumps, hysteresis=hyst, fs=float(fs), max_std=max_std, max_std_over_fs=max_std / fs,
        criterion_jump=criterion_jump, criterion_frequencies=crit_w, contact_loss=contact_loss,
        criterion_agrees=criterion_jump == bool(jumps),
        load=float(ds.attrs.get("tp", math.nan)), zeta=float(ds.attrs.get("zeta", math.nan)),
        refined=bool(refine), tol=tol)


def _branch_jumps(branch, w, s, status, impact, ends, period, hyst, floor, refine, prm, settings_array,
                  tol, locate) -> list[Jump]:
    """The jumps of one branch (arrays in sweep order), refined and merged (:func:`find_jumps`)."""
    # Grid points at the edges of hysteresis intervals: a branch change must happen there.
    forced = set()
    for lo, hi in hyst:
        for edge in (lo, hi):
            k = int(np.argmin(np.abs(w - edge)))
            forced.update({k - 1, k})
    found: list[Jump] = []
    d = np.abs(np.diff(s))
    carried = (-1, None)  # (grid point, follow info) of an orbit a flank's follow reached
    units: dict = {}  # the step grids' unit tables (numerics.period_table.unit_table), per step count
    for i in _candidates(s, status, floor, forced):
        jump = Jump(branch=branch, w_before=float(w[i]), w_after=float(w[i + 1]), w_located=None,
                    std_before=float(s[i]), std_after=float(s[i + 1]),
                    kind=_kind(w[i], s[i], w[i + 1], s[i + 1]),
                    impact_before=int(impact[i]), impact_after=int(impact[i + 1]))
        verdict = None
        if refine:
            r = None
            if locate == "fold" and status[i] == STATUS_OK:
                r = fold_jump(prm, settings_array, w[i], ends[i], s[i], int(period[i]),
                              w[i + 1], s[i + 1], ends[i + 1], tol,
                              int(period[i + 1]) if status[i + 1] == STATUS_OK else 0,
                              carried[1] if carried[0] == i and period[i] == period[i - 1] else None,
                              units)
                carried = (i + 1, r["carry"]) if r is not None and "carry" in r else (-1, None)
            if r is None:
                r = refine_jump(prm, settings_array, w[i], ends[i], s[i],
                                w[i + 1], s[i + 1], tol)
            if r["ok"]:
                verdict = r["is_jump_shape"] and r["d_final"] >= floor
                if verdict:
                    jump.w_located = round(r.get("w_fold", 0.5 * (r["w_lo"] + r["w_hi"])), 9)
                    jump.bracket = (r["w_lo"], r["w_hi"])
                    jump.persistence = r["persistence"]
                    jump.size_located = r["s_hi"] - r["s_lo"]
                    jump.kind = _kind(r["w_lo"], r["s_lo"], r["w_hi"], r["s_hi"])
        if verdict is None:  # not refined (or refinement diverged): judge from the grid
            nbs = [d[k] for k in (i - 1, i + 1) if 0 <= k < d.size and np.isfinite(d[k])]
            verdict = bool(d[i] > UNREFINED_FACTOR * (np.mean(nbs) if nbs else 0.0))
        if verdict:
            found.append(jump)
    return _merge(found, tol)


def _merge(found: list[Jump], tol: float) -> list[Jump]:
    """One jump per discontinuity: neighbouring grid intervals can refine to the same one.

    That happens when a grid point falls (within tol) on the jump itself, so both intervals
    around it bracket it.  ``found`` is in sweep order; merged jumps span both intervals and
    keep the location of the larger refined change.
    """
    out: list[Jump] = []
    for j in found:
        prev = out[-1] if out else None
        if (prev is not None and j.w_located is not None and prev.w_located is not None
                and abs(j.w_located - prev.w_located) <= tol and prev.w_after == j.w_before):
            best = max((prev, j), key=lambda x: abs(x.size_located or 0.0))
            out[-1] = Jump(branch=j.branch, w_before=prev.w_before, w_after=j.w_after,
                           w_located=best.w_located, std_before=prev.std_before, std_after=j.std_after,
                           kind=best.kind, bracket=best.bracket, persistence=best.persistence,
                           size_located=best.size_located, impact_before=prev.impact_before,
                           impact_after=j.impact_after)
        else:
            out.append(j)
    return out


def _widen(lo: float, hi: float, jumps: list[Jump]) -> tuple[float, float]:
    """Stretch a grid hysteresis interval to the located jumps at its ends.

    The grid interval runs between the first and last grid points where the branches differ;
    the loop really ends at the jumps whose grid brackets contain those end points (a finer
    step may move a jump slightly beyond its grid bracket, so no fixed margin is used).
    """
    new_lo, new_hi = lo, hi
    for j in jumps:
        if j.w_located is None:
            continue
        a, b = sorted((j.w_before, j.w_after))
        if a - 1e-12 <= lo <= b + 1e-12:
            new_lo = min(new_lo, j.w_located)
        if a - 1e-12 <= hi <= b + 1e-12:
            new_hi = max(new_hi, j.w_located)
    return (float(new_lo), float(new_hi))


def _sub_grid_loops(jumps: list[Jump], hyst: list[tuple[float, float]], step: float, tol: float) -> list[tuple[float, float]]:
    """Hysteresis loops narrower than the grid, from an up jump and a reverse down jump.

    With no grid point inside the loop the branches agree at every grid frequency, but the
    located jumps show it: the up branch jumps A -> B at w1, the down branch B -> A at w2 < w1.
    Only loops wider than the location tolerance are reported (narrower ones are not resolved).
    """
    out = []
    for ju in (j for j in jumps if j.branch == "up" and j.w_located is not None):
        for jd in (j for j in jumps if j.branch == "down" and j.w_located is not None):
            lo, hi = sorted((ju.w_located, jd.w_located))
            reverse = (ju.std_after - ju.std_before) * (jd.std_after - jd.std_before) < 0
            if reverse and tol < hi - lo <= 1.5 * step and jd.w_located < ju.w_located \
                    and not any(a - 1e-12 <= lo and hi <= b + 1e-12 for a, b in hyst):
                out.append((float(lo), float(hi)))
    return out


__all__ = ["Jump", "JumpAnalysis", "find_jumps", "fold_jump", "hysteresis_intervals", "hysteresis_mask", "refine_jump"]
