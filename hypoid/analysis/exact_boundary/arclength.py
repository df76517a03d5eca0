"""Pseudo-arclength continuation of k equations in k + 1 unknowns (the curves' common engine).

The systems continued here (:mod:`.folds`, :mod:`.grazing`) give their Jacobians by central
differences with the steps below.
"""
from __future__ import annotations

import numpy as np

from hypoid.analysis.cancellation import check
from hypoid.analysis.continuation import bordered_newton_step, illinois_point, illinois_update
from hypoid.analysis.orbits import ShootingError

#: Relative steps of the central differences in w and lambda, and the absolute one in x.
FD_REL = 1e-6
FD_X = 1e-6
MAX_CORRECTOR = 10


def tangent(A, previous):
    """Unit null vector of the k x (k+1) ``A``, oriented like ``previous``."""
    _, _, vt = np.linalg.svd(A)
    t = vt[-1]
    if previous is not None and np.dot(t, previous) < 0.0:
        t = -t
    return t / np.linalg.norm(t)


class Arclength:
    """Keller's pseudo-arclength on ``system.evaluate(u) -> (F, A, extra)`` in scaled unknowns
    ``z = u / scale``: predict along the tangent, correct by Newton on ``F = 0`` plus
    ``tau . (z - z_pred) = 0``.  Turning points of the curve in any coordinate are passed.
    ``cancelled()`` is asked before every correction (each a few period maps); True raises
    :class:`~hypoid.analysis.cancellation.Cancelled`."""

    def __init__(self, system, scale, *, ds=0.02, ds_min=1e-4, ds_max=0.2, min_cos=0.97, cancelled=None):
        self.system = system
        self.scale = np.asarray(scale, float)
        self.ds, self.ds_min, self.ds_max, self.min_cos = ds, ds_min, ds_max, min_cos
        self.cancelled = cancelled
        #: indices (in the last run's points) reached by a hop over a corner
        self.hops = []

    def _eval(self, z):
        r = self.system.evaluate(z * self.scale)
        if r is None:
            return None
        F, A, extra = r
        return F, A * self.scale[None, :], extra

    def correct(self, z_pred, tau, constraint=None):
        """Newton from ``z_pred`` on the hyperplane ``tau . (z - z_pred) = 0`` (or on
        ``constraint = (n, z_ref)``); returns ``(z, A, extra, iterations)`` or None.

        Chord iterations: the Jacobian of the first iterate is reused while the residual falls
        fast (a full Jacobian costs 9 period maps, a residual one), then refreshed; the
        converged point gets a full evaluation for its tangent."""
        check(self.cancelled)
        n, zr = (tau, z_pred) if constraint is None else constraint
        z = z_pred.copy()
        r = self._eval(z)
        if r is None:
            return None
        F, A, extra = r
        fresh = True
        last = np.inf
        for it in range(1, MAX_CORRECTOR + 1):
            if not np.all(np.isfinite(F)):
                return None
            dz = bordered_newton_step(A, F, n, z - zr)
            if dz is None:
                return None
            size = float(np.max(np.abs(dz)))
            if not np.isfinite(size) or size > 1.0:
                return None
            z = z + dz
            if size < 1e-9:
                r = self._eval(z) if not fresh else r
                if r is None:
                    return None
                return z, r[1], r[2], it
            if size > 0.3 * last and not fresh:
                # the chord stalls: refresh the Jacobian here
                r = self._eval(z)
                if r is None:
                    return None
                F, A, extra = r
                fresh = True
            else:
                F = self.system.residual(z * self.scale)
                if F is None:
                    return None
                fresh = False
            last = size
        return None

    def run(self, z0, tau0, stop, max_points=200):
        """Follow the curve from the point ``z0`` (on it) along ``tau0``.  ``stop(z, points)``
        returns a reason string to end the curve (the point that triggered it is kept).
        Returns ``(zs, taus, extras, reason)``."""
        r = self.correct(z0, tau0, (np.eye(z0.size)[int(np.argmax(np.abs(tau0)))], z0))
        if r is None:
            raise ShootingError("the start point of the curve did not converge")
        z, A, extra, _ = r
        tau = tangent(A, tau0)
        zs, taus, extras = [z], [tau], [extra]
        ds = self.ds
        reason = "max_points"
        while len(zs) < max_points:
            step = self.correct(z + ds * tau, tau)
            ok = step is not None
            if ok:
                z_new, A_new, extra_new, it = step
                tau_new = tangent(A_new, tau)
                ok = float(np.dot(tau_new, tau)) >= self.min_cos and np.linalg.norm(z_new - z) < 3 * ds
            if not ok:
                ds *= 0.5
                if ds >= self.ds_min:
                    continue
                # a corner of the curve: the orbit grazes a contact boundary there, where the
                # monodromy jumps (saltation), so the curve is only piecewise smooth.  Hop over
                # it with larger steps along the last tangent onto the next smooth piece.
                hop = None
                for dh in (0.01, 0.03, 0.1):
                    step = self.correct(z + dh * tau, tau)
                    if step is not None:
                        t_h = tangent(step[1], tau)
                        if float(np.dot(t_h, tau)) > 0.5:
                            hop = step, t_h
                            break
                if hop is None:
                    reason = "step_too_small"
                    break
                (z_new, A_new, extra_new, it), tau_new = hop
                self.hops.append(len(zs))
                ds = self.ds
            z, tau, extra = z_new, tau_new, extra_new
            zs.append(z)
            taus.append(tau)
            extras.append(extra)
            if it <= 3:
                ds = min(self.ds_max, 1.5 * ds)
            why = stop(z * self.scale, zs)
            if why:
                reason = why
                break
        return zs, taus, extras, reason

    def locate(self, z0, tau0, ds, value, max_iter=30, tol=1e-12, s_tol=1e-11):
        """Zero of ``value(z, tau)`` between ``z0`` (s = 0) and the next point (s = ds) by an
        Illinois secant on s, points corrected on the planes ``tau0 . (z - z0 - s tau0) = 0``."""
        fa = value(z0, tau0)
        r = self.correct(z0 + ds * tau0, tau0)
        if r is None:
            return None
        tb = tangent(r[1], tau0)
        fb = value(r[0], tb)
        a, b = 0.0, ds
        best = (r[0], tb, r[2])
        side = 0
        for _ in range(max_iter):
            if fa * fb > 0.0:
                return None
            s = illinois_point(a, fa, b, fb)
            r = self.correct(z0 + s * tau0, tau0)
            if r is None:
                return best
            t = tangent(r[1], tau0)
            f = value(r[0], t)
            best = (r[0], t, r[2])
            if abs(f) < tol or b - a < s_tol:
                break
            a, fa, b, fb, side = illinois_update(s, f, a, fa, b, fb, side)
        return best
