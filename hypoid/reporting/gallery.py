"""One representative point per impact type of a sweep (the paper's Figs 8 and 9)."""
from __future__ import annotations

import numpy as np

from hypoid.numerics.impact import ImpactType
from hypoid.solve.results import SweepResult


def representatives(result: SweepResult) -> dict[ImpactType, tuple[str, float]]:
    """For each impact type in the sweep, a typical point: the middle of the longest stretch of
    consecutive grid points of that type on one branch (up first on a tie).  The middle of a
    stretch is far from the transitions, where a point would be least typical."""
    best: dict[ImpactType, tuple[int, str, float]] = {}
    w = result.frequency
    for d in result.directions:
        codes = result.branch(d)["impact"].values.astype(int)
        # boundaries of runs of equal codes
        edges = np.flatnonzero(np.diff(codes)) + 1
        starts, ends = np.r_[0, edges], np.r_[edges, codes.size]
        for s, e in zip(starts, ends):
            t = ImpactType(int(codes[s]))
            if t is ImpactType.UNKNOWN:
                continue
            if t not in best or e - s > best[t][0]:
                best[t] = (e - s, d, float(w[(s + e - 1) // 2]))
    return {t: (best[t][1], best[t][2]) for t in ImpactType if t in best}
