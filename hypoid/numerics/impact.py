"""Tooth impact types (Wang & Lim 2011, Figure 6): the one place the rules live.

A steady response is classified by which contact regimes it visits over the steady window:
drive-side contact (p >= 1), free flight inside the backlash (-1 < p < 1), back-side contact
(p <= -1).  The kernels record the visited regimes as a bit mask while they integrate (contact
switches are located exactly, so no visit is missed between samples); sampled signals are
reduced to the same mask by :func:`mask_from_signal`.
"""
from __future__ import annotations

import enum

import numpy as np
from numba import njit

BIT_DRIVE, BIT_GAP, BIT_BACK = 1, 2, 4


class ImpactType(enum.IntEnum):
    """Impact type codes as stored in results (0: unknown, e.g. a diverged point)."""

    UNKNOWN = 0
    N1 = 1
    N2 = 2
    N3 = 3
    S1 = 4
    S2 = 5
    D = 6

    @property
    def description(self) -> str:
        return DESCRIPTIONS[self]

    @property
    def family(self) -> str:
        """'no impact', 'single-sided' or 'double-sided' (the paper's marker classes)."""
        return {"N": "no impact", "S": "single-sided", "D": "double-sided"}.get(self.name[0], "unknown")


DESCRIPTIONS = {
    ImpactType.UNKNOWN: "not classified (no valid steady response)",
    ImpactType.N1: "no impact: drive-side contact throughout (p >= 1, Fd trough > 0)",
    ImpactType.N2: "no impact: no contact at all (-1 < p < 1, Fd = 0)",
    ImpactType.N3: "no impact: back-side contact throughout (p <= -1, Fd peak < 0)",
    ImpactType.S1: "single-sided impact, drive side: leaves and re-enters p >= 1, never reaches -1 (Fd trough = 0)",
    ImpactType.S2: "single-sided impact, back side: leaves and re-enters p <= -1, never reaches 1 (Fd peak = 0)",
    ImpactType.D: "double-sided impact: reaches both p >= 1 and p <= -1 (Fd above and below 0)",
}


@njit(cache=True, nogil=True)
def impact_from_mask(mask):
    """Impact type code from the bit mask of visited regimes."""
    drive = (mask & BIT_DRIVE) != 0
    gap = (mask & BIT_GAP) != 0
    back = (mask & BIT_BACK) != 0
    if drive and back:
        return 6  # D
    if drive:
        return 4 if gap else 1  # S1 / N1
    if back:
        return 5 if gap else 3  # S2 / N3
    if gap:
        return 2  # N2
    return 0


def mask_from_signal(p) -> int:
    """Visited-regime mask of a sampled displacement signal ``p`` (dimensionless)."""
    p = np.asarray(p, dtype=float)
    if p.size == 0 or not np.all(np.isfinite(p)):
        return 0
    mask = 0
    if np.any(p >= 1.0):
        mask |= BIT_DRIVE
    if np.any((p > -1.0) & (p < 1.0)):
        mask |= BIT_GAP
    if np.any(p <= -1.0):
        mask |= BIT_BACK
    return mask


def classify(p) -> ImpactType:
    """Impact type of a sampled steady displacement signal ``p``."""
    return ImpactType(impact_from_mask(mask_from_signal(p)))
