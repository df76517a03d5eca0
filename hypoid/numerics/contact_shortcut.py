"""The always-in-contact shortcut of the steady state (``S_SHORTCUT``, RK4 only).

In one contact regime the period map is affine, ``x -> Phi x + c``, and its fixed point is the
periodic orbit.  It is taken only when provably equivalent to iterating: the orbit through the
fixed point stays in contact with a margin larger than a bound on the transient's excursion from
it (``max_j |Phi^j e| * max_n |row 0 of the partial maps|``).  Called by
:func:`hypoid.numerics.steady.solve_frequency_sampled`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.period_stats import PS_MASK, PS_PMAX, PS_PMIN
from hypoid.numerics.period_table import build_affine_maps
from hypoid.numerics.regimes import regime_bit
from hypoid.numerics.rk4 import rk4_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.numerics.tangent import spectral_radius


@njit(cache=True, nogil=True)
def affine_period_map(maps_r):
    """Period map ``(Phi, c)`` of one regime and the largest row-0 norm of the partial maps."""
    a00, a01, a10, a11, c0, c1 = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
    row0 = 1.0
    for n in range(maps_r.shape[0]):
        m = maps_r[n]
        b00 = m[0] * a00 + m[1] * a10
        b01 = m[0] * a01 + m[1] * a11
        b10 = m[2] * a00 + m[3] * a10
        b11 = m[2] * a01 + m[3] * a11
        d0 = m[0] * c0 + m[1] * c1 + m[4]
        d1 = m[2] * c0 + m[3] * c1 + m[5]
        a00, a01, a10, a11, c0, c1 = b00, b01, b10, b11, d0, d1
        nr = abs(a00) + abs(a01)
        if nr > row0:
            row0 = nr
    return a00, a01, a10, a11, c0, c1, row0


@njit(cache=True, nogil=True)
def transient_excursion(a00, a01, a10, a11, e0, e1, row0, margin):
    """max over j >= 0 of |Phi^j e|_inf (the transient's stroboscopic deviation), or the first
    partial maximum whose ``row0`` multiple reaches ``margin``: the shortcut's test
    ``margin > row0 * max`` has failed then, so the rest need not be iterated (an unstable or
    slowly decaying ``Phi`` would otherwise run the whole iteration limit)."""
    best = max(abs(e0), abs(e1))
    if row0 * best >= margin:
        return best
    x0, x1 = e0, e1
    for _ in range(100000):
        y0 = a00 * x0 + a01 * x1
        y1 = a10 * x0 + a11 * x1
        x0, x1 = y0, y1
        nrm = max(abs(x0), abs(x1))
        if nrm > best:
            best = nrm
            if row0 * best >= margin:
                break
        if nrm < 1e-6 * best or nrm < 1e-300:
            break
    return best


@njit(cache=True, nogil=True)
def contact_fixed_point(x, r, prm, w, h, table, maps, built, shift, tol, ps, xs, phi):
    """The periodic orbit of contact regime ``r`` (+-1), if iterating from ``x`` provably reaches it.

    In one regime the period map is affine, ``x -> Phi x + c``; its fixed point ``xs`` (returned
    in ``xs`` after one verifying period, whose record is ``ps``) is the orbit.  It is what the
    stroboscopic loop would converge to from ``x`` when the orbit stays in regime ``r`` over the
    whole period (``ps``'s mask) with a margin larger than the transient's largest excursion in
    p, ``max_j |Phi^j e| * max_n |row 0 of the partial maps|`` (``e = x - xs``): then every
    period of the transient is in regime ``r`` too.  Returns the verifying period's closing
    error (relative), or ``inf`` when the test fails; ``phi`` (2x2) receives ``Phi``, the
    orbit's monodromy.
    """
    if built[r + 1] == 0:
        build_affine_maps(table, h, r, prm, RK4_A, RK4_B, RK4_C, maps[r + 1])
        built[r + 1] = 1
    a00, a01, a10, a11, c0, c1, row0 = affine_period_map(maps[r + 1])
    det = (1.0 - a00) * (1.0 - a11) - a01 * a10
    if not abs(det) > 1e-12:
        return np.inf
    phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1] = a00, a01, a10, a11
    xs0 = ((1.0 - a11) * c0 + a01 * c1) / det
    xs1 = (a10 * c0 + (1.0 - a00) * c1) / det
    xs[0] = xs0
    xs[1] = xs1
    rk4_period(xs, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps, np.zeros((0, 3)), 0,
               np.zeros((0, 2)))
    if r == 1:
        margin = ps[PS_PMIN] - 1.0
    else:
        margin = -1.0 - ps[PS_PMAX]
    scale = 1.0 + max(abs(xs0), abs(xs1))
    dev = max(abs(xs[0] - xs0), abs(xs[1] - xs1)) / scale
    if int(ps[PS_MASK]) != regime_bit(r) or not dev <= tol or not margin > 0.0:
        return np.inf
    bound = row0 * transient_excursion(a00, a01, a10, a11, x[0] - xs0, x[1] - xs1, row0, margin)
    if margin > bound:
        return dev
    return np.inf


@njit(cache=True, nogil=True)
def adopt_contact_fixed_point(phi, xs, x, orbit, Jt):
    """Take the contact regime's fixed point ``xs`` (from :func:`contact_fixed_point`, its period
    map's linear part ``phi``) as the steady orbit: the state, the orbit's one point and the
    monodromy; returns the monodromy's spectral radius."""
    Jt[0, 0], Jt[0, 1], Jt[1, 0], Jt[1, 1] = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
    x[0] = xs[0]
    x[1] = xs[1]
    orbit[0, 0] = xs[0]
    orbit[0, 1] = xs[1]
    return spectral_radius(Jt)
