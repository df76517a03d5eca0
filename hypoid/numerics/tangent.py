"""The largest Lyapunov exponent of the engine's RK4 period map, from its tangent dynamics.

The tangent dynamics are those of the *discretization the sweeps iterate*: the exact Jacobian of
one mesh period of :func:`hypoid.numerics.rk4.rk4_period` (its Jacobian option: the affine
step maps, with the discrete saltation at every located contact switch), not of a second model.

* At a periodic point of period m the exponent is ``ln rho(M) / (m T)``, ``M`` the monodromy of
  ``P^m`` at the orbit (what renormalised tangent iteration converges to; here it is exact).
* Elsewhere a tangent vector rides along the last periods integrated (Benettin et al. 1980):
  ``v <- J_k v``, renormalised every period, ``lambda = sum ln|J_k v| / (n T)``.  Its error is
  the spread of the estimates over the two halves of the window about the whole-window one
  (:func:`exponent_estimate`), so "settled" is a measured statement: that error within the
  tolerance ``lyapunov_tol``, or within :data:`SETTLED_FRACTION` of the exponent itself.

The exponent is per unit of dimensionless time (omega_n t), so ``-zeta`` is the contraction rate
of the undamped-contact linear oscillator.  The motion of a point is classified from it
(:func:`classify_motion`); the codes are :data:`MOTION_NAMES`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

#: Tangent periods discarded before averaging (the vector aligns with the dominant direction).
BURN = 32
#: At least this many tangent periods, else the exponent counts as not settled.
MIN_PERIODS = 32
#: An exponent has also settled when its error is within this fraction of its size: its sign is
#: then known, whatever ``lyapunov_tol``.  On a chaotic attractor the error (two half-window
#: estimates against the whole) scatters like 1 / sqrt(n): at Tp 0.5, zeta 0.005, w 0.62 it was
#: 0.0006-0.0046 for an exponent of 0.046-0.057 over twelve start states 1e-15 apart, so the
#: absolute test alone (1e-3) read 2 of them chaotic and 10 not converged.
SETTLED_FRACTION = 0.25

MOTION_NONE, MOTION_PERIODIC, MOTION_QUASI_PERIODIC, MOTION_CHAOTIC, MOTION_DIVERGED, MOTION_NOT_CONVERGED = range(6)
MOTION_NAMES = ("none", "periodic", "quasi_periodic", "chaotic", "diverged", "not_converged")


@njit(cache=True, nogil=True)
def spectral_radius(J):
    """Largest modulus of the eigenvalues of a 2x2 matrix (the Floquet multipliers)."""
    tr = J[0, 0] + J[1, 1]
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    disc = 0.25 * tr * tr - det
    if disc >= 0.0:
        sq = np.sqrt(disc)
        return max(abs(0.5 * tr + sq), abs(0.5 * tr - sq))
    return np.sqrt(det)


@njit(cache=True, nogil=True)
def orbit_exponent(rho, m, period):
    """``ln rho / (m T)``: the exponent of a period-m orbit whose monodromy has spectral radius
    ``rho`` (:func:`spectral_radius`; ``T``: the mesh period); -inf for a nilpotent one."""
    if rho <= 0.0:
        return -np.inf
    return np.log(rho) / (m * period)


@njit(cache=True, nogil=True)
def tangent_step(J, v):
    """``v <- J v / |J v|``; returns ``ln |J v|`` and resets ``J`` to the identity (the next
    period's Jacobian accumulates from there)."""
    a = J[0, 0] * v[0] + J[0, 1] * v[1]
    b = J[1, 0] * v[0] + J[1, 1] * v[1]
    nrm = np.sqrt(a * a + b * b)
    J[0, 0] = 1.0
    J[0, 1] = 0.0
    J[1, 0] = 0.0
    J[1, 1] = 1.0
    if not (nrm > 0.0 and np.isfinite(nrm)):
        v[0] = np.sqrt(0.5)
        v[1] = np.sqrt(0.5)
        return np.nan
    v[0] = a / nrm
    v[1] = b / nrm
    return np.log(nrm)


@njit(cache=True, nogil=True)
def exponent_estimate(growth, lo, hi, period):
    """``(lambda, error)`` from the per-period log growths ``growth[lo:hi]``.

    The error is how far the estimates over either half of the window lie from the estimate
    over all of it: it shrinks like 1 / n where the tangent vector merely rotates (complex
    multipliers: a slow transient towards a stable orbit), like 1 / sqrt(n) on a chaotic
    attractor, and stays where the exponent drifts.  Infinite with fewer than
    :data:`MIN_PERIODS` periods or a non-finite growth.
    """
    n = hi - lo
    if n <= 0:
        return np.nan, np.inf
    half = lo + n // 2
    first = 0.0
    second = 0.0
    for j in range(lo, half):
        first += growth[j]
    for j in range(half, hi):
        second += growth[j]
    lam = (first + second) / (n * period)
    if n < MIN_PERIODS or not np.isfinite(lam):
        return lam, np.inf
    lam1 = first / ((half - lo) * period)
    lam2 = second / ((hi - half) * period)
    return lam, max(abs(lam1 - lam), abs(lam2 - lam))


@njit(cache=True, nogil=True)
def state_growth(strobe, lo, hi, period):
    """Rate at which the stroboscopic states ``strobe[lo:hi + 1]`` (rows ``(p, p')``) grow:
    ``ln(E4 / E1) / (3 n T / 4)`` with ``E_q`` the largest ``|x|`` in quarter q of the n periods,
    NaN unless ``E1 < E2 < E3 < E4`` (steady growth) or with fewer than :data:`MIN_PERIODS`.

    Why: the equation is piecewise linear with bounded forcing, so at amplitudes far beyond the
    backlash the gap and the forcing vanish relative to the state and the state itself evolves
    like a tangent vector.  Where that homogeneous limit is parametrically unstable (the
    bilinear-stiffness Mathieu tongues at light damping: Tp 0.99, zeta 0.01, w 1.8875, growth
    rate 0.0021, the same with DOP853 and RK4 at 256-4096 steps) the response grows without
    bound at the rate of its own Lyapunov exponent, slowly enough not to reach
    ``DIVERGENCE_BOUND`` within ``max_periods``; a bounded attractor's envelope does not grow.
    The envelope over quarters (not single samples) makes a period-m rotation irrelevant.
    """
    n = hi - lo
    if n < MIN_PERIODS:
        return np.nan
    q = n // 4
    env = np.zeros(4)
    for i in range(4):
        for j in range(lo + 1 + i * q, lo + 1 + (i + 1) * q):
            env[i] = max(env[i], np.sqrt(strobe[j, 0] * strobe[j, 0] + strobe[j, 1] * strobe[j, 1]))
    if not (0.0 < env[0] < env[1] < env[2] < env[3] and np.isfinite(env[3])):
        return np.nan
    return np.log(env[3] / env[0]) / (3 * q * period)


@njit(cache=True, nogil=True)
def classify_motion(status_ok, diverged, lam, err, tol, one_regime, growth):
    """The motion code of a point (:data:`MOTION_NAMES`).

    Periodic where the steady-state test passed; diverged where the state blew up.  Elsewhere
    the exponent decides once it has settled (``err <= tol``, or ``err <= SETTLED_FRACTION *
    |lam|``: its sign is known): ``lam > tol`` chaotic,
    ``|lam| <= tol`` quasi-periodic, ``lam < -tol`` periodic (a stable orbit of a period above
    ``max_order``, or one the transient had not reached within ``max_periods``); not converged
    while it has not.  ``tol`` <= 0 or a NaN exponent: no exponent was computed.

    ``one_regime``: the tangent window never left one contact regime.  The period map is affine
    there, and an affine map has no chaotic or quasi-periodic attractor: a positive exponent is
    the slow escape from an unstable orbit (the in-contact Mathieu instability near w = 2), a
    transient, so not converged.

    ``growth``: :func:`state_growth` over the same window.  A settled positive exponent with the
    state itself growing steadily faster than ``tol`` is a response growing without bound
    (diverged), not chaos: a chaotic attractor is bounded.
    """
    if diverged:
        return MOTION_DIVERGED
    if status_ok:
        return MOTION_PERIODIC
    if not np.isfinite(lam) or tol <= 0.0:
        return MOTION_NOT_CONVERGED
    if not (err <= tol or err <= SETTLED_FRACTION * abs(lam)):
        return MOTION_NOT_CONVERGED
    if one_regime:
        return MOTION_PERIODIC if lam < -tol else MOTION_NOT_CONVERGED
    if lam > tol and growth > tol:
        return MOTION_DIVERGED
    if lam > tol:
        return MOTION_CHAOTIC
    if lam < -tol:
        return MOTION_PERIODIC
    return MOTION_QUASI_PERIODIC
