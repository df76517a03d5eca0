"""A turning point of an orbit curve continued in a second parameter (the cusp in zeta, say)."""
from __future__ import annotations

import numpy as np

from hypoid.analysis.exact_boundary.arclength import Arclength, tangent
from hypoid.analysis.exact_boundary.curves import Cusp
from hypoid.analysis.exact_boundary.folds import OrbitCurveSystem, orbit_labels, scale_for


class TurnTracker:
    """Continue one turning point in lambda of an orbit curve in a second parameter mu (zeta for
    Tp*, Tp for zeta*): the cusp of a fold curve, or the top of a back-side grazing curve.

    At the new mu the curve is found on the plane through the predicted turning point normal to
    the previous one's tangent (the curve crosses it transversally near its new turning point),
    then the turning point in lambda is located along the curve by a secant on the tangent's
    lambda part.  :meth:`step` returns ``(Cusp, label, evaluations)``, the label of the orbit
    there (:func:`~hypoid.analysis.exact_boundary.folds.orbit_labels`).
    """

    def __init__(self, make_path, n_min, kind: str = "fold"):
        self.make_path = make_path
        self.n_min = n_min
        self.kind = kind
        self.history = []  # (mu, u, tau_scaled, scale)

    def start(self, mu, cusp: Cusp):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, self.kind, self.n_min)
        u = np.array([cusp.p0, cusp.v0, cusp.w, cusp.value])
        scale = scale_for(u)
        r = system.evaluate(u)
        tau = tangent(r[1] * scale[None, :], None)
        self.history = [(mu, u, tau, scale)]
        return system

    def step(self, mu):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, self.kind, self.n_min)
        mu0, u0, tau0, scale = self.history[-1]
        if len(self.history) >= 2:
            mu1, u1, _, _ = self.history[-2]
            pred = u0 + (u0 - u1) * (mu - mu0) / (mu0 - mu1)
        else:
            pred = u0.copy()
        cont = Arclength(system, scale)
        z_pred = pred / scale
        r = cont.correct(z_pred, tau0, (tau0, z_pred))
        if r is None:
            return None
        z, A, _, _ = r
        tau = tangent(A, tau0)
        # the turning point is the zero of the tangent's lambda part, which is linear in the arclength
        # s there (lambda ~ lambda* - c s^2): secant steps along the curve, each corrected on
        # the plane normal to the tangent at the first point
        d = tau
        s0, f0 = 0.0, d[3]
        s1 = 0.01 if f0 > 0 else -0.01
        zc, tc = z, d
        for _ in range(6):
            rr = cont.correct(z + s1 * d, d)
            if rr is None:
                return None
            t1 = tangent(rr[1], d)
            f1 = t1[3]
            zc, tc = rr[0], t1
            if abs(f1) < 1e-7 or f1 == f0:
                break
            s0, f0, s1 = s1, f1, s1 - f1 * (s1 - s0) / (f1 - f0)
        if abs(tc[3]) > 1e-4:
            return None
        if np.dot(tc, tau0) < 0:
            tc = -tc
        uc = zc * scale
        if not path.inside(uc[3]):
            return "left_range"
        self.history.append((mu, uc, tc, scale))
        obs = orbit_labels(self.kind, system.monodromy(uc))[0]
        return Cusp(w=float(uc[2]), value=float(uc[3]), p0=float(uc[0]), v0=float(uc[1]),
                    observable=True), obs, system.evaluations


def track_to(tracker: TurnTracker, mu: float, min_step: float = 1e-4, max_step: float = 0.004):
    """Advance the tracker to ``mu`` in steps of at most ``max_step`` (so the secant predictor
    stays on the same curve of turning points), halving the step while the corrector fails.
    Returns ``(Cusp, label)`` at ``mu``, ``"left_range"``, or None (the corrector failed)."""
    mu0 = tracker.history[-1][0]
    target = mu
    step = float(np.clip(mu - mu0, -max_step, max_step))
    res = None
    while abs(tracker.history[-1][0] - target) > 1e-14:
        cur = tracker.history[-1][0]
        nxt = cur + step if abs(target - cur) > abs(step) else target
        r = tracker.step(nxt)
        if r is None:
            step *= 0.5
            if abs(step) < min_step:
                return None
            continue
        if isinstance(r, str):
            return r
        res = r[0], r[1]
    return res
