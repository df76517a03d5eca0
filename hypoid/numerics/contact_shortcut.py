"""The always-in-contact shortcut of the steady state (``S_SHORTCUT``, RK4 only).

In one contact regime the period map is affine, ``x -> Phi x + c``, and its fixed point is the
periodic orbit.  It is taken only when provably equivalent to iterating: the orbit through the
fixed point stays in contact with a margin larger than a bound on the transient's excursion from
it (``max_j |Phi^j e| * max_n |row 0 of the partial maps|``).  Called by
:func:`hypoid.numerics.steady.solve_frequency_sampled`.

The orbit and its margin do not depend on the start state; only the excursion bound does.  So the
orbit is data (:func:`contact_orbit`, layout ``CO_*``) and the test from a start state is applied
to it (:func:`contact_fixed_point_of`): a sweep computes each frequency's orbit once for both
directions (:func:`hypoid.numerics.branch_sweep.contact_orbits`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.period_stats import NPS, PS_MASK, PS_PMAX, PS_PMIN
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


#: The contact orbit of one frequency and regime, as data (:func:`contact_orbit`): what the
#: shortcut's test needs besides the start state, so the test can be repeated from other states
#: (a later period, the other sweep direction) without recomputing it.
(CO_STATE, CO_XS0, CO_XS1, CO_XE0, CO_XE1, CO_A00, CO_A01, CO_A10, CO_A11, CO_ROW0, CO_MARGIN,
 CO_DEV) = range(12)
CO_PS = 12  # the verifying period's record, NPS values from here
NCO = CO_PS + NPS
#: ``CO_STATE``: not computed; the orbit passed the start-independent tests; it failed them.
CO_NONE, CO_USABLE, CO_FAILED = 0, 1, 2


@njit(cache=True, nogil=True)
def contact_orbit(r, prm, w, h, table, maps, built, shift, tol, out):
    """The periodic orbit of contact regime ``r`` (+-1) at ``w``, into ``out`` (:data:`NCO`).

    In one regime the period map is affine, ``x -> Phi x + c``; its fixed point ``xs`` is the
    orbit.  One verifying period from ``xs`` gives its record and end state ``xe``, its margin
    from the contact boundary and its closing error (relative); the orbit is ``CO_USABLE`` when
    it stays in regime ``r`` over the whole period (the record's mask), closes within ``tol`` and
    has a positive margin, and ``CO_FAILED`` otherwise.  Nothing here depends on the start state:
    :func:`contact_fixed_point_of` applies the test that does.
    """
    out[CO_STATE] = CO_FAILED
    if built[r + 1] == 0:
        build_affine_maps(table, h, r, prm, RK4_A, RK4_B, RK4_C, maps[r + 1])
        built[r + 1] = 1
    a00, a01, a10, a11, c0, c1, row0 = affine_period_map(maps[r + 1])
    det = (1.0 - a00) * (1.0 - a11) - a01 * a10
    if not abs(det) > 1e-12:
        return
    xs0 = ((1.0 - a11) * c0 + a01 * c1) / det
    xs1 = (a10 * c0 + (1.0 - a00) * c1) / det
    xe = np.empty(2)
    xe[0] = xs0
    xe[1] = xs1
    ps = np.empty(NPS)
    rk4_period(xe, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, ps, np.zeros((0, 3)), 0,
               np.zeros((0, 2)))
    if r == 1:
        margin = ps[PS_PMIN] - 1.0
    else:
        margin = -1.0 - ps[PS_PMAX]
    scale = 1.0 + max(abs(xs0), abs(xs1))
    dev = max(abs(xe[0] - xs0), abs(xe[1] - xs1)) / scale
    out[CO_XS0], out[CO_XS1], out[CO_XE0], out[CO_XE1] = xs0, xs1, xe[0], xe[1]
    out[CO_A00], out[CO_A01], out[CO_A10], out[CO_A11] = a00, a01, a10, a11
    out[CO_ROW0], out[CO_MARGIN], out[CO_DEV] = row0, margin, dev
    for i in range(NPS):
        out[CO_PS + i] = ps[i]
    if int(ps[PS_MASK]) == regime_bit(r) and dev <= tol and margin > 0.0:
        out[CO_STATE] = CO_USABLE


@njit(cache=True, nogil=True)
def contact_fixed_point_of(orbit, x, ps, xs, phi):
    """The shortcut's test of a :func:`contact_orbit` from start state ``x``: iterating from
    ``x`` provably reaches the orbit when its margin is larger than the transient's largest
    excursion in p, ``max_j |Phi^j e| * max_n |row 0 of the partial maps|`` (``e = x - xs``):
    then every period of the transient stays in the regime too.  Returns the verifying period's
    closing error, with its record in ``ps``, its end state in ``xs`` and ``Phi`` (the orbit's
    monodromy) in ``phi`` (2x2); or ``inf`` when the test fails (nothing written then)."""
    if orbit[CO_STATE] != CO_USABLE:
        return np.inf
    a00, a01, a10, a11 = orbit[CO_A00], orbit[CO_A01], orbit[CO_A10], orbit[CO_A11]
    row0 = orbit[CO_ROW0]
    margin = orbit[CO_MARGIN]
    bound = row0 * transient_excursion(a00, a01, a10, a11, x[0] - orbit[CO_XS0], x[1] - orbit[CO_XS1], row0, margin)
    if not margin > bound:
        return np.inf
    for i in range(NPS):
        ps[i] = orbit[CO_PS + i]
    xs[0] = orbit[CO_XE0]
    xs[1] = orbit[CO_XE1]
    phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1] = a00, a01, a10, a11
    return orbit[CO_DEV]


@njit(cache=True, nogil=True)
def contact_fixed_point(x, r, prm, w, h, table, maps, built, shift, tol, ps, xs, phi):
    """The periodic orbit of contact regime ``r`` (+-1), if iterating from ``x`` provably reaches
    it: :func:`contact_orbit`, then :func:`contact_fixed_point_of` (returns and fills as that)."""
    orbit = np.empty(NCO)
    contact_orbit(r, prm, w, h, table, maps, built, shift, tol, orbit)
    return contact_fixed_point_of(orbit, x, ps, xs, phi)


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
