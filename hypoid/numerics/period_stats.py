"""The per-period record both period steppers fill while they integrate, and the steady window's
statistics combined from it.

Per period: the integrals of Fd, (Fd - Fs)^2 and L Fd (corrected trapezoid per regime segment,
:func:`quad_terms`; the Dormand-Prince stepper carries them as extra states instead), the
extremes of Fd and p (p's in-step extrema from the cubic Hermite interpolant of each step,
:func:`observe_step_values`), the mask of the contact regimes visited and the number of contact
switches.  :func:`window_statistics` turns the records of a window of whole periods into the
point's STD, mean, extremes and impact mask.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP
from hypoid.numerics.regimes import regime_bit


# Per-period record: integrals over the period, extremes, visited-regime mask, switch count.
PS_IFD, PS_IFD2, PS_ILFD, PS_FDMIN, PS_FDMAX, PS_PMIN, PS_PMAX, PS_MASK, PS_EVENTS = range(9)
NPS = 9
#: Length of a period's *regime record*, the record's tail ``ps[PS_MASK:]`` (regimes visited,
#: switch count): all the steady loop reads of a transient period that is not (yet) a window's,
#: at about half the cost of the whole record (no force evaluations, quadrature or extrema).
REGIME_RECORD = NPS - PS_MASK


@njit(cache=True, nogil=True)
def quad_terms(s, fd0, dfd0, l0, dl0, fd1, dfd1, l1, dl1, shift):
    """The integrals of Fd, (Fd - shift)^2 and L Fd over a sub-interval of length ``s`` inside
    one regime.

    Corrected trapezoid rule (Euler-Maclaurin with exact end derivatives): exact for cubics,
    4th order like RK4, and never straddles a contact switch, where Fd jumps.
    """
    c = s * s / 12.0
    ifd = 0.5 * s * (fd0 + fd1) + c * (dfd0 - dfd1)
    g0 = fd0 - shift
    g1 = fd1 - shift
    ifd2 = 0.5 * s * (g0 * g0 + g1 * g1) + c * (2.0 * g0 * dfd0 - 2.0 * g1 * dfd1)
    ilfd = 0.5 * s * (l0 * fd0 + l1 * fd1) + c * (dl0 * fd0 + l0 * dfd0 - dl1 * fd1 - l1 * dfd1)
    return ifd, ifd2, ilfd


@njit(cache=True, nogil=True)
def reset_period_stats(ps):
    ps[PS_IFD] = 0.0
    ps[PS_IFD2] = 0.0
    ps[PS_ILFD] = 0.0
    ps[PS_FDMIN] = np.inf
    ps[PS_FDMAX] = -np.inf
    ps[PS_PMIN] = np.inf
    ps[PS_PMAX] = -np.inf
    ps[PS_MASK] = 0.0
    ps[PS_EVENTS] = 0.0


@njit(cache=True, nogil=True)
def observe_values(fdmin, fdmax, pmin, pmax, mask, p, fd, r):
    """The running extrema and regime mask after one observed state."""
    if fd < fdmin:
        fdmin = fd
    if fd > fdmax:
        fdmax = fd
    if p < pmin:
        pmin = p
    if p > pmax:
        pmax = p
    return fdmin, fdmax, pmin, pmax, mask | regime_bit(r)


@njit(cache=True, nogil=True)
def observe(ps, p, fd, r):
    (ps[PS_FDMIN], ps[PS_FDMAX], ps[PS_PMIN], ps[PS_PMAX], mask) = observe_values(
        ps[PS_FDMIN], ps[PS_FDMAX], ps[PS_PMIN], ps[PS_PMAX], int(ps[PS_MASK]), p, fd, r)
    ps[PS_MASK] = float(mask)


@njit(cache=True, nogil=True)
def hermite_extrema(p0, d0, p1, d1):
    """``(p_lo, th_lo, p_hi, th_hi)``: min and max over theta in [0, 1] of the cubic Hermite
    interpolant with end values ``p0``, ``p1`` and end slopes ``d0``, ``d1`` (scaled by the step).

    H(th) = p0 + d0 th + c2 th^2 + c3 th^3; interior extrema are the roots of H' (a quadratic).
    The interpolant reproduces the step's solution to O(h^4), so its extremum is the in-step
    extremum (read off the grid, p_min / p_max are off by ~A (w h)^2 / 8).
    """
    c2 = 3.0 * (p1 - p0) - 2.0 * d0 - d1
    c3 = 2.0 * (p0 - p1) + d0 + d1
    lo, tlo, hi, thi = p0, 0.0, p0, 0.0
    if p1 < lo:
        lo, tlo = p1, 1.0
    if p1 > hi:
        hi, thi = p1, 1.0
    # H'(th) = d0 + 2 c2 th + 3 c3 th^2
    qa = 3.0 * c3
    qb = 2.0 * c2
    qc = d0
    r0 = -1.0
    r1 = -1.0
    if abs(qa) <= 1e-14 * (abs(qb) + abs(qc)):
        if qb != 0.0:
            r0 = -qc / qb
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = np.sqrt(disc)
            q = -0.5 * (qb + (sq if qb >= 0.0 else -sq))  # the numerically stable pair
            if q != 0.0:
                r0 = q / qa
                r1 = qc / q
            else:
                r0 = 0.0
    for th in (r0, r1):
        if 0.0 < th < 1.0:
            val = p0 + th * (d0 + th * (c2 + th * c3))
            if val < lo:
                lo, tlo = val, th
            if val > hi:
                hi, thi = val, th
    return lo, tlo, hi, thi


#: Largest |weight| of an end slope in the cubic Hermite basis: max of theta (1 - theta)^2 on [0, 1].
HERMITE_SLOPE_WEIGHT = 4.0 / 27.0


@njit(cache=True, nogil=True)
def monotone_step(p0, d0, p1, d1):
    """True when the step's cubic Hermite interpolant is monotone, so that its extremes are its
    ends: both end slopes (scaled by the step) within [0, 3] times the chord (de Boor and
    Swartz's box, inside Fritsch and Carlson's monotonicity region)."""
    dp = p1 - p0
    if dp > 0.0:
        return 0.0 <= d0 <= 3.0 * dp and 0.0 <= d1 <= 3.0 * dp
    if dp < 0.0:
        return 3.0 * dp <= d0 <= 0.0 and 3.0 * dp <= d1 <= 0.0
    return False


@njit(cache=True, nogil=True)
def step_envelope(p0, d0, p1, d1):
    """``(lb, ub)``, bounds of the step's cubic Hermite interpolant: its end values' range
    widened by ``(4/27)(|d0| + |d1|)`` (the Hermite slope weights peak at 4/27) and by a
    rounding margin far above the cubic's evaluation error."""
    spread = HERMITE_SLOPE_WEIGHT * (abs(d0) + abs(d1)) + 1e-13 * (abs(p0) + abs(p1) + abs(d0) + abs(d1))
    return min(p0, p1) - spread, max(p0, p1) + spread


@njit(cache=True, nogil=True)
def quiet_side(lb, ub, m, r):
    """True when p within ``[lb, ub]`` in regime ``r`` crosses no contact boundary whose regime
    bit is not in ``m`` yet (so an excursion there cannot change the mask)."""
    if r > 0:
        return lb >= 1.0 or (m & BIT_GAP) != 0
    if r < 0:
        return ub <= -1.0 or (m & BIT_GAP) != 0
    return (ub < 1.0 or (m & BIT_DRIVE) != 0) and (lb > -1.0 or (m & BIT_BACK) != 0)


@njit(cache=True, nogil=True)
def excursion_bits(m, lo, hi, r):
    """``m`` with the bit of every regime that p's in-step range ``[lo, hi]`` enters from ``r``."""
    if r > 0 and lo < 1.0:
        m |= BIT_GAP
    elif r < 0 and hi > -1.0:
        m |= BIT_GAP
    elif r == 0:
        if hi >= 1.0:
            m |= BIT_DRIVE
        if lo <= -1.0:
            m |= BIT_BACK
    return m


@njit(cache=True, nogil=True)
def observe_step_values(pmin, pmax, m, p0, v0, p1, v1, s, r):
    """Fold the in-step extrema of p over a (sub-)step of length ``s`` in regime ``r`` into the
    period record: p_min / p_max from the Hermite interpolant, and the regime bit of a grazing
    excursion that leaves the regime and comes back inside the step (the step's ends, all the
    kernel checks, stay in ``r``).  Observation only: the step itself is unchanged.

    Most steps cannot change the record.  A monotone step's extremes are its ends, which the
    record holds already and which lie in r (:func:`monotone_step`).  Otherwise, when the
    interpolant's envelope (:func:`step_envelope`) stays inside the running p range and on the
    step's side of every contact boundary not yet flagged (:func:`quiet_side`), the extrema are
    not solved for (the record is then exactly what solving would have left).

    Returns the updated ``(p_min, p_max, mask)``.
    """
    d0 = v0 * s
    d1 = v1 * s
    if monotone_step(p0, d0, p1, d1):
        return pmin, pmax, m
    lb, ub = step_envelope(p0, d0, p1, d1)
    if lb >= pmin and ub <= pmax and quiet_side(lb, ub, m, r):
        return pmin, pmax, m
    lo, _, hi, _ = hermite_extrema(p0, d0, p1, d1)
    if lo < pmin:
        pmin = lo
    if hi > pmax:
        pmax = hi
    return pmin, pmax, excursion_bits(m, lo, hi, r)


@njit(cache=True, nogil=True)
def observe_step_mask(m, p0, v0, p1, v1, s, r):
    """The regime bits :func:`observe_step_values` folds in, without the p range: the same mask,
    since an envelope on the quiet side of every unflagged boundary bounds the extrema there
    whatever the running range (the regime record of a transient period)."""
    d0 = v0 * s
    d1 = v1 * s
    if monotone_step(p0, d0, p1, d1):
        return m
    lb, ub = step_envelope(p0, d0, p1, d1)
    if quiet_side(lb, ub, m, r):
        return m
    lo, _, hi, _ = hermite_extrema(p0, d0, p1, d1)
    return excursion_bits(m, lo, hi, r)


@njit(cache=True, nogil=True)
def observe_step(ps, p0, v0, p1, v1, s, r):
    """:func:`observe_step_values` on a period record."""
    ps[PS_PMIN], ps[PS_PMAX], m = observe_step_values(ps[PS_PMIN], ps[PS_PMAX], int(ps[PS_MASK]), p0, v0, p1, v1,
                                                      s, r)
    ps[PS_MASK] = float(m)


@njit(cache=True, nogil=True)
def window_statistics(pstats, lo, hi, period, shift):
    """Combine per-period records ``pstats[lo:hi]`` into steady-window statistics.

    Returns ``(fd_std, fd_mean, fd_min, fd_max, p_min, p_max, mask, switches_per_period,
    lfd_mean)``: time averages over the whole periods of the window (the integrals are exact per
    regime segment, so the STD converges at the integrator's order).
    """
    ifd = 0.0
    ifd2 = 0.0
    ilfd = 0.0
    fdmin = np.inf
    fdmax = -np.inf
    pmin = np.inf
    pmax = -np.inf
    mask = 0
    events = 0.0
    for j in range(lo, hi):
        ifd += pstats[j, PS_IFD]
        ifd2 += pstats[j, PS_IFD2]
        ilfd += pstats[j, PS_ILFD]
        fdmin = min(fdmin, pstats[j, PS_FDMIN])
        fdmax = max(fdmax, pstats[j, PS_FDMAX])
        pmin = min(pmin, pstats[j, PS_PMIN])
        pmax = max(pmax, pstats[j, PS_PMAX])
        mask |= int(pstats[j, PS_MASK])
        events += pstats[j, PS_EVENTS]
    nwin = hi - lo
    tw = nwin * period
    mean = ifd / tw
    std = np.sqrt(max(ifd2 / tw - (mean - shift) ** 2, 0.0))
    return std, mean, fdmin, fdmax, pmin, pmax, mask, events / nwin, ilfd / tw
