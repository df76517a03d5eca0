"""The generic explicit Runge-Kutta machinery the steppers share, driven by tableaux as data
(:mod:`hypoid.numerics.tableau`): the stage routine, a step with directly evaluated coefficients,
the complex-step derivatives of one step, and the PI step-size controller of an embedded pair.

One stage routine serves every method (scipy's ``rk.py`` pattern: a method is only its tableau):
the fixed-step RK4 period (:mod:`hypoid.numerics.rk4`) uses it for the partial steps around a
contact switch, the adaptive Dormand-Prince period (:mod:`hypoid.numerics.dopri5`) for every
step.  Everything is module level with ``cache=True, nogil=True`` so threads run branches in
parallel and warm processes start at once.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.numerics.equation import NCOEF, NSTATE, acceleration, coefficient_row, derivatives, phasor_coefficients


#: Step-size controller constants (Hairer, Norsett & Wanner; Gustafsson's PI control).  The
#: exponents depend on the embedded error estimate's order q: see :func:`controller`.
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
(CTRL_SAFETY, CTRL_MIN, CTRL_MAX, CTRL_ALPHA, CTRL_BETA, CTRL_REJECT) = range(6)


def controller(error_order: int) -> np.ndarray:
    """PI controller constants for an embedded pair whose error estimate is of order ``q``:
    ``(safety, min factor, max factor, alpha, beta, rejection exponent)`` with the classical
    ``alpha = 0.7 / (q + 1)``, ``beta = 0.4 / (q + 1)`` and ``-1 / (q + 1)`` after a rejection
    (the local error of the estimate scales like ``h^(q + 1)``)."""
    if error_order < 1:
        raise ValueError("a step-size controller needs an embedded error estimate (error_order >= 1)")
    q1 = float(error_order + 1)
    return np.array([SAFETY, MIN_FACTOR, MAX_FACTOR, 0.7 / q1, 0.4 / q1, -1.0 / q1])


@njit(cache=True, nogil=True)
def accepted_factor(ctrl, err, err_prev):
    """Step-size factor after an accepted step (PI control on this and the previous error)."""
    if err <= 0.0:
        return ctrl[CTRL_MAX]
    factor = ctrl[CTRL_SAFETY] * err ** (-ctrl[CTRL_ALPHA]) * err_prev ** ctrl[CTRL_BETA]
    return min(ctrl[CTRL_MAX], max(ctrl[CTRL_MIN], factor))


@njit(cache=True, nogil=True)
def rejected_factor(ctrl, err):
    """Step-size factor after a rejected step (``err > 1``; no PI memory there)."""
    return max(ctrl[CTRL_MIN], ctrl[CTRL_SAFETY] * err ** ctrl[CTRL_REJECT])


@njit(cache=True, nogil=True)
def stage_workspace(n_stages):
    """Scratch arrays of :func:`rk_stages`: stage coefficients, stages, a stage state, a state."""
    return np.empty((n_stages, NCOEF)), np.empty((n_stages, NSTATE)), np.empty(NSTATE), np.zeros(NSTATE)


@njit(cache=True, nogil=True)
def rk_stages(y, h, r, prm, shift, A, stage_cf, K, ytmp):
    """The generic explicit Runge-Kutta stages: ``K[i] = f(y + h sum_j A[i, j] K[j])``.

    ``stage_cf[i]`` holds the coefficient row at the stage time (from a table or evaluated
    directly); the regime ``r`` is fixed over the step.
    """
    rk_stages_from(y, h, r, prm, shift, A, stage_cf, K, ytmp, 0)


@njit(cache=True, nogil=True)
def rk_stages_from(y, h, r, prm, shift, A, stage_cf, K, ytmp, first):
    """:func:`rk_stages` from stage ``first`` on, ``K[:first]`` given (FSAL: ``first = 1``)."""
    s = A.shape[0]
    for i in range(first, s):
        for j in range(NSTATE):
            ytmp[j] = y[j]
        for m in range(i):
            a = A[i, m]
            if a != 0.0:
                for j in range(NSTATE):
                    ytmp[j] += h * a * K[m, j]
        derivatives(stage_cf[i], ytmp, r, prm, shift, K[i])


@njit(cache=True, nogil=True)
def rk_combine(y, h, B, K, out):
    for j in range(NSTATE):
        acc = 0.0
        for i in range(B.shape[0]):
            acc += B[i] * K[i, j]
        out[j] = y[j] + h * acc


@njit(cache=True, nogil=True)
def direct_step(t, y, h, r, w, prm, phasors, shift, A, B, C, stage_cf, K, ytmp, out):
    """One step with the coefficients evaluated at the stage times ``t + C h`` (once per
    distinct time: RK4's two midpoint stages share theirs; ``phasors``: the case's
    :func:`~hypoid.numerics.equation.harmonic_phasors`)."""
    for i in range(C.shape[0]):
        if i > 0 and C[i] == C[i - 1]:
            stage_cf[i, :] = stage_cf[i - 1, :]
        else:
            coefficient_row(t + C[i] * h, w, prm, phasors, stage_cf[i])
    rk_stages(y, h, r, prm, shift, A, stage_cf, K, ytmp)
    rk_combine(y, h, B, K, out)


#: Imaginary step of the complex-step derivative; any tiny value works (no subtraction occurs).
CSTEP = 1e-30


@njit(cache=True, nogil=True)
def rk_step_complex(t0, s, p, v, r, w, prm, phasors, A, B, C, cf, kp, kv):
    """One explicit RK step of length ``s`` from time ``t0`` on the state ``(p, v)`` in regime ``r``.

    Generic in the number type: called with complex arguments it yields complex-step
    derivatives.  Same tableau and stage order as the engine's ``direct_step``, and like it
    evaluates the coefficients once per distinct stage time.  ``cf`` (``(s, 2)``), ``kp``,
    ``kv`` (``(s,)``) are complex scratch arrays (:func:`step_derivatives` allocates them once).
    """
    ns = C.shape[0]
    for i in range(ns):
        if i > 0 and C[i] == C[i - 1]:
            cf[i, 0] = cf[i - 1, 0]
            cf[i, 1] = cf[i - 1, 1]
        else:
            c, F, k, dk, L, dL = phasor_coefficients(t0 + C[i] * s + 0j, w, prm, phasors)
            cf[i, 0] = c
            cf[i, 1] = F
    return rk_step_on(cf, s, p, v, r, prm, A, B, kp, kv)


@njit(cache=True, nogil=True)
def rk_step_on(cf, s, p, v, r, prm, A, B, kp, kv):
    """:func:`rk_step_complex` with the stage coefficients ``cf[i] = (c, F)`` given; ``kp``,
    ``kv`` receive the stages (stage i reads only the earlier ones)."""
    ns = B.shape[0]
    for i in range(ns):
        yp = p + 0j
        yv = v + 0j
        for m in range(i):
            a = A[i, m]
            if a != 0.0:
                yp += s * a * kp[m]
                yv += s * a * kv[m]
        kp[i] = yv
        kv[i] = acceleration(yp, yv, r, cf[i, 0], cf[i, 1], prm)
    ap = 0j
    av = 0j
    for i in range(ns):
        ap += B[i] * kp[i]
        av += B[i] * kv[i]
    return p + s * ap, v + s * av


@njit(cache=True, nogil=True)
def step_derivatives(t0, s, p, v, r, w, prm, phasors, A, B, C, out):
    """Derivatives of one RK step's end state: ``out[:, 0:2]`` d/d(p, v), ``out[:, 2]`` d/dt0,
    ``out[:, 3]`` d/ds (rows: p, v), by complex steps of size :data:`CSTEP`.

    The state derivatives leave the stage times real, so their two steps share one set of
    real stage coefficients; only the time derivatives evaluate coefficients at complex times
    (once per distinct stage time, as everywhere).
    """
    e = CSTEP * 1j
    ns = C.shape[0]
    cf = np.empty((ns, 2), dtype=np.complex128)
    for i in range(ns):
        if i > 0 and C[i] == C[i - 1]:
            cf[i, 0] = cf[i - 1, 0]
            cf[i, 1] = cf[i - 1, 1]
        else:
            c, F, k, dk, L, dL = phasor_coefficients(t0 + C[i] * s, w, prm, phasors)
            cf[i, 0] = c
            cf[i, 1] = F
    cfc = np.empty((ns, 2), dtype=np.complex128)
    kp = np.empty(ns, dtype=np.complex128)
    kv = np.empty(ns, dtype=np.complex128)
    for q in range(4):
        if q < 2:
            p1, v1 = rk_step_on(cf, s + 0j, p + (e if q == 0 else 0j), v + (e if q == 1 else 0j), r, prm, A, B,
                                kp, kv)
        else:
            p1, v1 = rk_step_complex(t0 + (e if q == 2 else 0j), s + (e if q == 3 else 0j), p + 0j, v + 0j,
                                     r, w, prm, phasors, A, B, C, cfc, kp, kv)
        out[0, q] = p1.imag / CSTEP
        out[1, q] = v1.imag / CSTEP
