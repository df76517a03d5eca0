"""The dimensionless NLTV hypoid equation: the one place it is written down.

    p'' + L(t) k_r(t) [2 zeta g(p, p') + f(p)] = Tp lambda_p(t) + eta Tp lambda_g(t) - e''(t)

with L = (lambda_p^2 + eta lambda_g^2) / (1 + eta), the backlash dead zone f, the contact-only
damping g, and k_r = k on the drive side, rho * k on the coast (back) side (rho = 1 in the paper).
A viscous damping model (``damping_model = 1``: p'' + 2 zeta p' + L k_r f(p) = ...) serves
spur/helical pairs as in Kahraman & Singh (1991).
Every stepper, the event locator, the shooting code and the force output call the jitted
functions below; nothing else evaluates the coefficients or the mesh force.

Parameters reach the kernels as one flat float64 array (see :mod:`hypoid.model.layout`):

    [zeta, tp, eta, coast_ratio, damping_model, H,
     lambda_p: a_1, phi_1, ..., a_H, phi_H,
     lambda_g: ..., k: ..., e: ...]

``H`` is the number of harmonics stored per quantity (unused ones are zero); phases are in
radians.  Inside one contact regime (``r`` = +1 drive contact, 0 free flight, -1 back contact)
the equation is linear in the state ``(p, v)``, which the fixed-step kernel exploits.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from hypoid.model.layout import COAST_RATIO, DAMPING_MODEL, ETA, HEADER, NHARM, TP, VISCOUS, ZETA  # noqa: F401


@njit(cache=True, nogil=True)
def rotated(phasors, quantity, n, cx, sx):
    """Harmonic ``n`` of ``quantity`` at phase angle ``x`` (``cx, sx = cos x, sin x``) from its
    phasor ``(a cos phi, a sin phi)`` (:func:`harmonic_phasors`): ``(a cos(x + phi), a sin(x +
    phi))`` by angle addition.  The arrays are indexed, never sliced (a slice per call costs a
    reference count pair in a hot loop)."""
    ac = phasors[quantity, n - 1, 0]
    a_s = phasors[quantity, n - 1, 1]
    return ac * cx - a_s * sx, a_s * cx + ac * sx


@njit(cache=True, nogil=True)
def phasor_coefficients(t, w, prm, phasors):
    """:func:`coefficients` from the case's :func:`harmonic_phasors`: one cosine and one sine per
    harmonic order (the phase angle ``n w t`` is shared by the four quantities), each quantity's
    harmonic by angle addition.  Generic in the number type of ``t`` (complex: complex-step
    derivatives in time).  The steppers compute the phasors once per period and call this."""
    lp = lg = k = 1.0
    dlp = dlg = dk = e_dd_neg = 0.0
    for n in range(1, phasors.shape[1] + 1):
        nw = n * w
        x = nw * t
        cx = np.cos(x)
        sx = np.sin(x)
        c, sn = rotated(phasors, 0, n, cx, sx)
        lp += c
        dlp -= nw * sn
        c, sn = rotated(phasors, 1, n, cx, sx)
        lg += c
        dlg -= nw * sn
        c, sn = rotated(phasors, 2, n, cx, sx)
        k += c
        dk -= nw * sn
        c, sn = rotated(phasors, 3, n, cx, sx)
        e_dd_neg += nw * nw * c
    return combine_coefficients(lp, dlp, lg, dlg, k, dk, e_dd_neg, prm)


@njit(cache=True, nogil=True)
def coefficients(t, w, prm):
    """Time-varying coefficients at dimensionless time ``t`` and mesh frequency ``w``.

    Returns ``(c, F, k, dk, L, dL)``: stiffness factor ``c = L k``, right-hand side
    ``F = Tp lambda_p + eta Tp lambda_g - e''``, mesh stiffness ``k`` and its rate ``dk``, and the
    radius factor ``L`` with its rate ``dL``; each quantity is ``mean + sum_n a_n cos(n w t +
    phi_n)`` (mean 1, and 0 for the error ``e``).  A caller that evaluates many times computes
    the phasors once and calls :func:`phasor_coefficients`.
    """
    return phasor_coefficients(t, w, prm, harmonic_phasors(prm))


@njit(cache=True, nogil=True)
def regime_of(p):
    """Contact regime of displacement ``p``: +1 drive side, -1 back side, 0 inside the gap."""
    if p >= 1.0:
        return 1
    if p <= -1.0:
        return -1
    return 0


@njit(cache=True, nogil=True)
def side_stiffness(r, prm):
    """Stiffness ratio of the flank in contact: 1 on the drive side, ``coast_ratio`` on the back."""
    return prm[COAST_RATIO] if r < 0 else 1.0


@njit(cache=True, nogil=True)
def acceleration(p, v, r, c, F, prm):
    """p'' in regime ``r`` given the coefficients ``c = L k`` and ``F``."""
    if prm[DAMPING_MODEL] == VISCOUS:
        a = F - 2.0 * prm[ZETA] * v
        return a if r == 0 else a - c * side_stiffness(r, prm) * (p - r)
    if r == 0:
        return F
    return F - c * side_stiffness(r, prm) * (2.0 * prm[ZETA] * v + p - r)


@njit(cache=True, nogil=True)
def mesh_force(p, v, r, k, prm):
    """Dynamic mesh force Fd = k [2 zeta g(p, p') + f(p)] in regime ``r``.

    Viscous model: Fd = k f(p) + 2 zeta p' (the damper acts in and out of contact).
    """
    if prm[DAMPING_MODEL] == VISCOUS:
        fv = 2.0 * prm[ZETA] * v
        return fv if r == 0 else fv + k * side_stiffness(r, prm) * (p - r)
    if r == 0:
        return 0.0
    return k * side_stiffness(r, prm) * (2.0 * prm[ZETA] * v + p - r)


@njit(cache=True, nogil=True)
def mesh_force_rate(p, v, a, r, k, dk, prm):
    """dFd/dt in regime ``r`` (``a`` is p''); used by the 4th-order quadrature of Fd."""
    z2 = 2.0 * prm[ZETA]
    if prm[DAMPING_MODEL] == VISCOUS:
        return z2 * a if r == 0 else z2 * a + side_stiffness(r, prm) * (dk * (p - r) + k * v)
    if r == 0:
        return 0.0
    return side_stiffness(r, prm) * (dk * (z2 * v + p - r) + k * (z2 * a + v))


COEF_C, COEF_F, COEF_K, COEF_DK, COEF_L, COEF_DL = range(6)
NCOEF = 6
#: Augmented state: p, v and the running integrals of Fd, (Fd - shift)^2 and L Fd.
NSTATE = 5


@njit(cache=True, nogil=True)
def coefficient_row(t, w, prm, phasors, out):
    """Store the coefficients at time ``t`` (:func:`phasor_coefficients`, ``phasors`` the case's
    :func:`harmonic_phasors`) in ``out[0:6]`` (order ``c, F, k, dk, L, dL``)."""
    c, F, k, dk, L, dL = phasor_coefficients(t, w, prm, phasors)
    out[COEF_C] = c
    out[COEF_F] = F
    out[COEF_K] = k
    out[COEF_DK] = dk
    out[COEF_L] = L
    out[COEF_DL] = dL


@njit(cache=True, nogil=True)
def combine_coefficients(lp, dlp, lg, dlg, k, dk, e_dd_neg, prm):
    """The equation's coefficients ``(c, F, k, dk, L, dL)`` from the mesh quantities' values and
    rates (``e_dd_neg = -e''``): shared by the direct evaluation and the tabulated grid."""
    eta = prm[ETA]
    tp = prm[TP]
    L = (lp * lp + eta * lg * lg) / (1.0 + eta)
    dL = 2.0 * (lp * dlp + eta * lg * dlg) / (1.0 + eta)
    F = tp * lp + eta * tp * lg + e_dd_neg
    return L * k, F, k, dk, L, dL


@njit(cache=True, nogil=True)
def grid_phases(n_steps):
    """``cos`` and ``sin`` of ``pi q / N`` for ``q = 0 .. 2N - 1``, shape ``(2N, 2)``.

    On the tabulated grid ``t_j = j h / 2`` (``h = T / N``) the phase of harmonic ``n`` is
    ``n w t_j = pi (n j) / N`` whatever ``w`` is, so every harmonic at every grid point is an
    entry of this one table (index ``n j mod 2N``, exact integer reduction): the coefficient
    tables need no trigonometric call (:func:`unit_coefficient_table`).
    """
    out = np.empty((2 * n_steps, 2))
    for q in range(2 * n_steps):
        a = np.pi * q / n_steps
        out[q, 0] = np.cos(a)
        out[q, 1] = np.sin(a)
    return out


@njit(cache=True, nogil=True)
def harmonic_phasors(prm):
    """``(a_n cos phi_n, a_n sin phi_n)`` of every harmonic of the four mesh quantities, shape
    ``(4, H, 2)`` in the parameter layout's order (lambda_p, lambda_g, k, e)."""
    nh = int(prm[NHARM])
    out = np.empty((4, nh, 2))
    for q in range(4):
        for n in range(nh):
            i = HEADER + 2 * nh * q + 2 * n
            out[q, n, 0] = prm[i] * np.cos(prm[i + 1])
            out[q, n, 1] = prm[i] * np.sin(prm[i + 1])
    return out


@njit(cache=True, nogil=True)
def tabulated_series(phasors, quantity, j, phases, mean):
    """One quantity's value, rate and minus second derivative at grid point ``t_j`` at unit mesh
    frequency (the phases are w's whatever w is; the rates scale with w,
    :func:`unit_coefficient_table`): its :func:`harmonic_phasors` row rotated (:func:`rotated`)
    by the :func:`grid_phases` entries.  The phase index of harmonic n is ``n j mod 2N``,
    accumulated (``j <= 2N``, so one subtraction reduces each sum; no integer division)."""
    v = mean
    dv = 0.0
    dd_neg = 0.0
    period = phases.shape[0]
    q = 0
    for n in range(1, phasors.shape[1] + 1):
        q += j
        if q >= period:
            q -= period
        c, s = rotated(phasors, quantity, n, phases[q, 0], phases[q, 1])
        v += c
        dv -= n * s
        dd_neg += n * n * c
    return v, dv, dd_neg


#: Columns of the unit-frequency table (:func:`unit_coefficient_table`): the coefficients that do
#: not depend on w (c, k, L), the load part of F, and the rest of F and the rates per power of w.
UNIT_C, UNIT_G, UNIT_K, UNIT_DK, UNIT_L, UNIT_DL, UNIT_E = range(7)
NUNIT = 7


@njit(cache=True, nogil=True)
def unit_coefficient_table(prm, phases, out):
    """The step grid's coefficients with the frequency factored out, into ``out[j, 0:7]``.

    On the grid ``t_j = j T / (2N)`` the phase of every harmonic is ``pi n j / N`` whatever w is
    (:func:`grid_phases`), so c, k and L at the grid times do not depend on w, the rates dk and dL
    are w times theirs at w = 1, and ``-e''`` is w^2 times its own: one table per step count
    serves every frequency of a sweep (:func:`coefficient_table` scales it).  Columns: ``c``,
    ``G = Tp lambda_p + eta Tp lambda_g`` (F without ``-e''``), ``k``, ``dk / w``, ``L``,
    ``dL / w``, ``-e'' / w^2``.
    """
    ph = harmonic_phasors(prm)
    for j in range(out.shape[0]):
        lp, dlp, _ = tabulated_series(ph, 0, j, phases, 1.0)
        lg, dlg, _ = tabulated_series(ph, 1, j, phases, 1.0)
        k, dk, _ = tabulated_series(ph, 2, j, phases, 1.0)
        _, _, e_dd_neg = tabulated_series(ph, 3, j, phases, 0.0)
        (out[j, UNIT_C], out[j, UNIT_G], out[j, UNIT_K], out[j, UNIT_DK], out[j, UNIT_L],
         out[j, UNIT_DL]) = combine_coefficients(lp, dlp, lg, dlg, k, dk, 0.0, prm)
        out[j, UNIT_E] = e_dd_neg


@njit(cache=True, nogil=True)
def coefficient_table(w, unit, out):
    """:func:`coefficients` at the ``2N + 1`` step and half-step times ``t_j = j T / (2N)`` of one
    mesh period into ``out[j, 0:6]``, from the step count's :func:`unit_coefficient_table`."""
    w2 = w * w
    for j in range(out.shape[0]):
        out[j, COEF_C] = unit[j, UNIT_C]
        out[j, COEF_F] = unit[j, UNIT_G] + w2 * unit[j, UNIT_E]
        out[j, COEF_K] = unit[j, UNIT_K]
        out[j, COEF_DK] = w * unit[j, UNIT_DK]
        out[j, COEF_L] = unit[j, UNIT_L]
        out[j, COEF_DL] = w * unit[j, UNIT_DL]


@njit(cache=True, nogil=True)
def derivatives(cf, y, r, prm, shift, out):
    """Right-hand side of the augmented state in regime ``r`` from a coefficient row ``cf``.

    ``y = (p, v, int Fd, int (Fd - shift)^2, int L Fd)``: the integrals give time averages of
    the mesh force that converge at the integrator's order, even though Fd jumps at p = +-1.
    """
    p = y[0]
    v = y[1]
    fd = mesh_force(p, v, r, cf[COEF_K], prm)
    out[0] = v
    out[1] = acceleration(p, v, r, cf[COEF_C], cf[COEF_F], prm)
    out[2] = fd
    out[3] = (fd - shift) * (fd - shift)
    out[4] = cf[COEF_L] * fd


def static_state(prm: np.ndarray) -> np.ndarray:
    """Static deflection under the mean load: p = 1 + Fs (mean stiffness factor 1), p' = 0."""
    fs = (1.0 + prm[ETA]) * prm[TP]
    return np.array([1.0 + fs, 0.0])
