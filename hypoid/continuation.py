"""Pseudo-arclength continuation of periodic orbits in the mesh frequency w, with bifurcations.

Unknowns ``u = (p0, v0, w)`` (the orbit's state at phase 0 and the frequency); the branch is the
curve ``G(u) = P^n(x; w) - x = 0``.  Each step predicts along the tangent (the null vector of
``[J - I | dP/dw]``) and corrects by Newton on ``G = 0`` plus the arclength condition
``tau . (u - u_pred) = 0`` (Keller), so the curve is followed through folds where w turns back.
The step length adapts to the corrector's iteration count and to the turning of the tangent.

Between neighbouring orbits the test functions of the monodromy ``J`` (see
:func:`test_functions`) locate where a multiplier leaves the unit circle: ``det(J - I)`` (+1,
fold: the jump frequencies of the sweeps), ``det(J + I)`` (-1, period doubling) and ``det J - 1``
with a complex pair (torus).  Each is pinned down by a secant (Illinois) search on the arclength.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .floquet import shooting_system
from .orbits import NEWTON_TOL, PeriodicOrbit, ShootingError, make_orbit

#: Step-length control: grow after an easy corrector, shrink after a hard or failed one.
GROW = 1.5
SHRINK = 0.5
EASY_ITERATIONS = 3
MAX_CORRECTOR_ITERATIONS = 8
#: Reject a step whose tangent turns by more than this (cosine), so turns stay resolved.
MIN_TANGENT_COS = 0.95
#: Relative step of the central difference dP/dw.
DW_REL = 1e-6
BIFURCATION_TYPES = ("fold", "period_doubling", "torus")


def test_functions(J: np.ndarray) -> tuple[float, float, float, bool]:
    """``(det(J - I), det(J + I), det J - 1, complex pair?)`` of a 2x2 monodromy ``J``.

    For a 2x2 matrix ``det(J - s I) = det J - s tr J + s^2``: the first vanishes at a multiplier
    +1, the second at -1, the third (with a complex pair, whose modulus squared is det J) when
    the pair crosses the unit circle.
    """
    d = float(np.linalg.det(J))
    t = float(np.trace(J))
    return d - t + 1.0, d + t + 1.0, d - 1.0, t * t < 4.0 * d


@dataclass
class Bifurcation:
    """A located bifurcation of a branch: type, frequency and the orbit there."""

    type: str
    orbit: PeriodicOrbit
    branch: int = 0

    @property
    def w(self) -> float:
        return self.orbit.w

    def to_dict(self) -> dict:
        return {"type": self.type, "w": float(self.orbit.w), "fd_std": float(self.orbit.fd_std),
                "fd_mean": float(self.orbit.fd_mean), "branch": int(self.branch),
                "n_periods": int(self.orbit.n_periods),
                "multipliers": [[float(m.real), float(m.imag)] for m in self.orbit.multipliers]}


@dataclass
class Branch:
    """Orbits along one continuation curve, in arclength order, and its bifurcations."""

    points: list
    bifurcations: list = field(default_factory=list)
    n_periods: int = 1
    stop_reason: str = ""

    @property
    def w(self) -> np.ndarray:
        return np.array([o.w for o in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([o.stable for o in self.points])

    def folds(self) -> list:
        return [b for b in self.bifurcations if b.type == "fold"]


class Continuation:
    """Pseudo-arclength continuation of period-``n`` orbits of one load case.

    ``ds`` is the initial arclength step in the scaled unknowns ``(p0, v0, w / w_scale)``;
    ``dw_max`` caps the frequency advance of one step so smooth stretches stay sampled.
    """

    def __init__(self, prm: np.ndarray, n_min: int, n_periods: int = 1, *, ds: float = 0.01,
                 ds_min: float = 1e-7, ds_max: float = 0.5, dw_max: float = 0.005,
                 w_scale: float = 0.1, tol: float = NEWTON_TOL):
        self.prm = np.asarray(prm, float)
        self.n_min = int(n_min)
        self.n = int(n_periods)
        self.ds0, self.ds_min, self.ds_max, self.dw_max = ds, ds_min, ds_max, dw_max
        self.ws = w_scale
        self.tol = tol

    # -- the extended system -------------------------------------------------------------
    def system(self, u):
        """Residual, monodromy and dG/du (scaled w) at ``u = (p0, v0, w/ws)``."""
        w = u[2] * self.ws
        res, J, dpw, _ = shooting_system(u[:2].copy(), self.prm, w, self.n_min, self.n, DW_REL * w)
        A = np.empty((2, 3))
        A[:, :2] = J - np.eye(2)
        A[:, 2] = dpw * self.ws
        return res, J, A

    @staticmethod
    def tangent(A: np.ndarray, previous=None) -> np.ndarray:
        """Unit null vector of the 2x3 ``A`` (cross product of its rows), oriented like
        ``previous`` (or towards increasing w)."""
        t = np.cross(A[0], A[1])
        nrm = np.linalg.norm(t)
        if nrm == 0.0 or not np.isfinite(nrm):
            raise ShootingError("degenerate tangent (branch point?)")
        t /= nrm
        ref = previous if previous is not None else np.array([0.0, 0.0, 1.0])
        return t if np.dot(t, ref) >= 0.0 else -t

    def correct(self, u_pred, tau):
        """Newton on ``G(u) = 0``, ``tau . (u - u_pred) = 0``; returns ``(u, J, A, iterations)``."""
        u = u_pred.copy()
        for it in range(1, MAX_CORRECTOR_ITERATIONS + 1):
            res, J, A = self.system(u)
            if not np.all(np.isfinite(res)):
                return None
            r = float(np.max(np.abs(res)))
            scale = 1.0 + float(np.max(np.abs(u[:2])))
            M = np.vstack([A, tau])
            rhs = -np.concatenate([res, [np.dot(tau, u - u_pred)]])
            try:
                du = np.linalg.solve(M, rhs)
            except np.linalg.LinAlgError:
                return None
            if r <= self.tol * scale and np.max(np.abs(du)) <= 1e3 * self.tol * scale:
                return u, J, A, it
            u = u + du
        return None

    def orbit(self, u, J) -> PeriodicOrbit:
        return make_orbit(self.prm, u[2] * self.ws, u[:2], self.n, self.n_min, J)

    # -- following the curve -------------------------------------------------------------
    def run(self, x0, w0: float, w_min: float, w_max: float, direction: int = 1,
            max_points: int = 2000) -> Branch:
        """Follow the branch through the orbit ``x0`` at ``w0`` (a fixed point of ``P^n``, or
        close to one) in the direction of increasing (``+1``) or decreasing (``-1``) w until
        it leaves ``[w_min, w_max]``."""
        from .orbits import newton_fixed_point

        x, J, hist = newton_fixed_point(self.prm, w0, x0, self.n, self.n_min, self.tol)
        u = np.array([x[0], x[1], w0 / self.ws])
        _, J, A = self.system(u)
        tau = self.tangent(A, np.array([0.0, 0.0, float(direction)]))
        start = self.orbit(u, J)
        start.newton_residuals = hist
        us, Js, taus, dss, orbits = [u], [J], [tau], [], [start]
        ds = self.ds0
        reason = "max_points"
        while len(orbits) < max_points:
            # cap the frequency advance of one step
            ds_try = min(ds, self.dw_max / self.ws / max(abs(tau[2]), 1e-12))
            step = self.correct(u + ds_try * tau, tau)
            ok = step is not None
            if ok:
                u_new, J_new, A_new, it = step
                try:
                    tau_new = self.tangent(A_new, tau)
                except ShootingError:
                    ok = False
                else:
                    ok = float(np.dot(tau_new, tau)) >= MIN_TANGENT_COS
            if not ok:
                ds = SHRINK * ds_try
                if ds < self.ds_min:
                    reason = "step_too_small"
                    break
                continue
            u, J, tau = u_new, J_new, tau_new
            us.append(u)
            Js.append(J)
            taus.append(tau)
            dss.append(ds_try)
            orbits.append(self.orbit(u, J))
            if it <= EASY_ITERATIONS:
                ds = min(self.ds_max, GROW * ds_try)
            w = u[2] * self.ws
            if w < w_min or w > w_max:
                reason = "left_interval"
                break
            if len(us) > 8 and np.linalg.norm(u - us[0]) < ds_try and np.dot(tau, taus[0]) > 0:
                reason = "closed_loop"
                break
        branch = Branch(points=orbits, n_periods=self.n, stop_reason=reason)
        for i in range(len(dss)):
            kind = self._crossing(Js[i], Js[i + 1])
            if kind is not None:
                bif = self.locate(kind, us[i], taus[i], dss[i], Js[i], Js[i + 1])
                if bif is not None:
                    branch.bifurcations.append(Bifurcation(kind, bif))
        return branch

    @staticmethod
    def _crossing(Ja, Jb) -> str | None:
        fa, pa, ta, ca = test_functions(Ja)
        fb, pb, tb, cb = test_functions(Jb)
        if fa * fb < 0.0:
            return "fold"
        if pa * pb < 0.0:
            return "period_doubling"
        if ta * tb < 0.0 and ca and cb:
            return "torus"
        return None

    def locate(self, kind: str, u0, tau0, ds: float, J0, J1, max_iter: int = 40):
        """Root of the ``kind`` test function on the arclength between two neighbouring orbits:
        corrected points ``u(s)`` on the hyperplanes ``tau0 . (u - u0 - s tau0) = 0``, Illinois
        secant on ``s`` in ``(0, ds)``."""
        k = BIFURCATION_TYPES.index(kind)
        fa, fb = test_functions(J0)[k], test_functions(J1)[k]
        a, b = 0.0, ds
        best = None
        side = 0
        for _ in range(max_iter):
            s = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not a < s < b:
                s = 0.5 * (a + b)
            step = self.correct(u0 + s * tau0, tau0)
            if step is None:
                return best
            u, J, _, _ = step
            best = self.orbit(u, J)
            f = test_functions(J)[k]
            if abs(f) < 1e-14 or b - a < 1e-10 * ds:
                break
            if f * fa > 0.0:
                a, fa = s, f
                if side == -1:
                    fb *= 0.5
                side = -1
            else:
                b, fb = s, f
                if side == 1:
                    fa *= 0.5
                side = 1
        return best
