"""The contact regimes a stepper moves between: ``r`` = +1 drive contact (p >= 1), 0 free flight
in the gap, -1 back contact (p <= -1) (:func:`~hypoid.numerics.equation.regime_of`).

Within one regime the equation is smooth (linear in the state); the steppers detect that a step
left its regime (:func:`leaves`), which boundary p = +-1 it crossed and which regime it entered,
and record the regimes visited as the bits of :mod:`hypoid.numerics.impact` (:func:`regime_bit`).
"""
from __future__ import annotations

from numba import njit

from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP


@njit(cache=True, nogil=True)
def regime_bit(r):
    if r > 0:
        return BIT_DRIVE
    if r < 0:
        return BIT_BACK
    return BIT_GAP


@njit(cache=True, nogil=True)
def leaves(r, p):
    """True when ``p`` lies outside regime ``r`` (a contact switch happened)."""
    if r == 1:
        return p < 1.0
    if r == -1:
        return p > -1.0
    return p >= 1.0 or p <= -1.0


@njit(cache=True, nogil=True)
def switch_boundary(r, p_out):
    """The boundary p = +-1 crossed when leaving regime ``r`` towards ``p_out``."""
    if r != 0:
        return float(r)
    return 1.0 if p_out >= 1.0 else -1.0


@njit(cache=True, nogil=True)
def regime_after(r, b):
    """Regime entered when crossing boundary ``b`` from regime ``r``."""
    if r != 0:
        return 0
    return 1 if b > 0 else -1
