"""Stable responses that neither frequency sweep reaches.

A sweep follows one attractor by continuation, so a stable periodic response that coexists with
the swept ones, but is not connected to them along the sweep, never shows in the up or down
spectrum (at Tp 0.99 near w = 1.84-1.90 a large period-2 double-sided rattle does exactly that).
The periodic-orbit branches (:func:`hypoid.analysis.continuation.compute_branches`) do find it; this
module compares their stable parts with a sweep at the sweep's own grid frequencies.

Only grid frequencies bracketed by two stable orbits of one branch are judged (the orbit value
there is interpolated linearly between them), so the steep flank just before a fold, where a
coarse grid point and the orbit curve legitimately disagree, is never flagged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A stable orbit is "reached" by a sweep branch when their Fd STD agree to this fraction of the
#: larger of the two (an attractor the sweep is on agrees to ~1e-8; another differs by O(1)).
MARGIN = 0.05


@dataclass
class UnreachedResponse:
    """A run of grid frequencies where a stable orbit differs from every sweep branch."""

    w_min: float
    w_max: float
    n_periods: int
    fd_std_max: float
    impacts: list
    branch: int
    frequencies: list

    def to_dict(self) -> dict:
        return {"w_min": self.w_min, "w_max": self.w_max, "n_periods": self.n_periods,
                "fd_std_max": self.fd_std_max, "impacts": self.impacts, "branch": self.branch,
                "points": len(self.frequencies)}

    def describe(self, fmt=lambda w: f"{w:.3f}") -> str:
        span = fmt(self.w_min) if self.w_min == self.w_max else f"{fmt(self.w_min)}–{fmt(self.w_max)}"
        return f"{span} (period {self.n_periods}, {'/'.join(self.impacts)}, Fd STD up to {self.fd_std_max:.3g})"


def _stable_values(df, grid: np.ndarray) -> list[tuple[int, int, np.ndarray, np.ndarray, list]]:
    """Per branch and stable segment: (branch, period, grid indices covered, interpolated STD,
    impact name per grid index)."""
    out = []
    for (b, _), seg in df[df["stable"]].groupby(["branch", "segment"], sort=True):
        seg = seg.sort_values("point")
        w, v, imp = seg["w"].to_numpy(), seg["fd_std"].to_numpy(), seg["impact"].to_numpy()
        if w.size < 2:
            continue
        idx, vals, names = [], [], []
        for j in range(w.size - 1):  # a segment may turn back in w only at a fold (where it ends)
            lo, hi = sorted((w[j], w[j + 1]))
            for g in np.nonzero((grid >= lo) & (grid <= hi))[0]:
                t = 0.0 if hi == lo else (grid[g] - w[j]) / (w[j + 1] - w[j])
                idx.append(int(g))
                vals.append(v[j] + t * (v[j + 1] - v[j]))
                names.append(str(imp[j] if t < 0.5 else imp[j + 1]))
        if idx:
            out.append((int(b), int(seg["n_periods"].iloc[0]), np.array(idx), np.array(vals), names))
    return out


def unreached_responses(branches, result=None, margin: float = MARGIN) -> list[UnreachedResponse]:
    """Stable orbits of ``branches`` (a :class:`~hypoid.analysis.continuation.BranchSet`) that no branch of
    ``result`` (a :class:`~hypoid.solve.sweep.SweepResult`; default: the set's own seed sweep) shows,
    as runs of consecutive grid frequencies, ascending."""
    result = branches.sweep if result is None else result
    if result is None:
        return []
    df = branches.to_dataframe()
    if not len(df):
        return []
    grid = result.frequency
    swept = [result.branch(d)["fd_std"].values for d in result.directions]
    found = []
    for b, n, idx, vals, names in _stable_values(df, grid):
        off = []
        for g, v, name in zip(idx, vals, names):
            others = [s[g] for s in swept if np.isfinite(s[g])]
            if others and all(abs(v - s) > margin * max(abs(v), abs(s)) for s in others):
                off.append((g, v, name))
        folds = np.array(branches.branches[b].folds())
        step = float(np.min(np.diff(grid))) if grid.size > 1 else 0.0
        run: list = []
        for item in sorted(set(off)) + [None]:
            if run and (item is None or item[0] != run[-1][0] + 1):
                ws = [float(grid[g]) for g, _, _ in run]
                # within a grid step of this branch's fold the sweep merely left the branch one
                # step early (its discrete frequency step kicked it out of a shrinking basin)
                if folds.size and all(np.min(np.abs(folds - w)) <= step for w in ws):
                    run = [] if item is None else [item]
                    continue
                found.append(UnreachedResponse(
                    w_min=min(ws), w_max=max(ws), n_periods=n, fd_std_max=float(max(v for _, v, _ in run)),
                    impacts=sorted({name for _, _, name in run}), branch=b, frequencies=ws))
                run = []
            if item is not None:
                run.append(item)
    return sorted(found, key=lambda r: (r.w_min, r.n_periods))
