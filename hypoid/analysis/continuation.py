"""Pseudo-arclength continuation of periodic orbits in the mesh frequency w, with bifurcations.

Unknowns ``u = (p0, v0, w)`` (the orbit's state at phase 0 and the frequency); the branch is the
curve ``G(u) = P^n(x; w) - x = 0``.  Each step predicts along the tangent (the null vector of
``[J - I | dP/dw]``) and corrects by Newton on ``G = 0`` plus the arclength condition
``tau . (u - u_pred) = 0`` (Keller), so the curve is followed through folds where w turns back.
The step length adapts to the corrector's iteration count and to the turning of the tangent.

Between neighbouring orbits the test functions of the monodromy ``J`` (see
:func:`crossing_functions`) locate where a multiplier leaves the unit circle: ``det(J - I)`` (+1,
fold: the jump frequencies of the sweeps), ``det(J + I)`` (-1, period doubling) and ``det J - 1``
with a complex pair (torus).  Each is pinned down by a secant (Illinois) search on the arclength.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from hypoid.analysis.cancellation import check
from hypoid.analysis.coexistence import unreached_responses
from hypoid.analysis.orbits import (
    NEWTON_TOL,
    PeriodicOrbit,
    ShootingError,
    make_orbit,
    newton_fixed_point,
    param_array,
    shoot,
    steps_of,
)
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.numerics.floquet import iterate_map, shooting_system
from hypoid.numerics.period_table import steps_per_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.solve.settings import resolve_settings
from hypoid.solve.sweep import frequency_grid, sweep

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
#: Test-function values below this are rounding noise (no sign).
TEST_NOISE = 1e-10
#: A period-n orbit whose P^d-residual (d | n, d < n) falls below this has merged with a
#: period-d orbit (at the latter's period doubling).
COLLAPSE_TOL = 1e-3
#: ... or when it flips sign while below this (the path went through the period-d orbit).
FLIP_TOL = 0.2


def crossing_functions(J: np.ndarray) -> tuple[float, float, float, bool]:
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
        """Located fold frequencies of this branch, ascending."""
        return sorted(b.w for b in self.bifurcations if b.type == "fold")


class Continuation:
    """Pseudo-arclength continuation of period-``n`` orbits of one load case.

    ``ds`` is the initial arclength step in the scaled unknowns ``(p0, v0, w / w_scale)``;
    ``dw_max`` caps the frequency advance of one step so smooth stretches stay sampled;
    ``x_bound`` (half-backlash units) ends a branch whose start state grows beyond it.
    ``cancelled()`` is asked before every step's correction; True raises
    :class:`~hypoid.analysis.cancellation.Cancelled`.
    """

    def __init__(self, prm: np.ndarray, n_min: int, n_periods: int = 1, *, ds: float = 0.01,
                 ds_min: float = 1e-7, ds_max: float = 0.5, dw_max: float = 0.005,
                 w_scale: float = 0.1, tol: float = NEWTON_TOL, x_bound: float = 50.0, cancelled=None):
        self.prm = np.asarray(prm, float)
        self.n_min = int(n_min)
        self.n = int(n_periods)
        self.ds0, self.ds_min, self.ds_max, self.dw_max = ds, ds_min, ds_max, dw_max
        self.ws = w_scale
        self.tol = tol
        self.x_bound = x_bound
        self.cancelled = cancelled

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
        check(self.cancelled)
        u = u_pred.copy()
        for it in range(1, MAX_CORRECTOR_ITERATIONS + 1):
            res, J, A = self.system(u)
            if not np.all(np.isfinite(res)):
                return None
            r = float(np.max(np.abs(res)))
            scale = 1.0 + float(np.max(np.abs(u[:2])))
            du = bordered_newton_step(A, res, tau, u - u_pred)
            if du is None:
                return None
            if r <= self.tol * scale and np.max(np.abs(du)) <= 1e3 * self.tol * scale:
                return u, J, A, it
            u = u + du
        return None

    def separations(self, u) -> list:
        """``P^d(x) - x`` for the proper divisors d of n (empty for n = 1)."""
        out = []
        for d in range(1, self.n):
            if self.n % d == 0:
                res, _, _, _ = shooting_system(u[:2].copy(), self.prm, u[2] * self.ws, self.n_min, d, 0.0)
                out.append((d, res))
        return out

    def collapsed(self, u, previous) -> int:
        """The divisor d if the period-n orbit has merged with a period-d one between the
        separations ``previous`` and those at ``u``: the separation ``P^d(x) - x`` is below
        :data:`COLLAPSE_TOL`, or it flipped sign (the path went through the period-d orbit,
        a branch point of ``P^n``, onto the same orbits at the other phase).  Else 0."""
        scale = 1.0 + float(np.max(np.abs(u[:2])))
        for (d, r), (_, r0) in zip(self.separations(u), previous):
            small = min(np.max(np.abs(r)), np.max(np.abs(r0))) <= FLIP_TOL * scale
            if np.max(np.abs(r)) <= COLLAPSE_TOL * scale or (small and np.dot(r, r0) < 0.0):
                return d
        return 0

    def orbit(self, u, J) -> PeriodicOrbit:
        return make_orbit(self.prm, u[2] * self.ws, u[:2], self.n, self.n_min, J)

    # -- following the curve -------------------------------------------------------------
    def run(self, x0, w0: float, w_min: float, w_max: float, direction: int = 1,
            max_points: int = 2000) -> Branch:
        """Follow the branch through the orbit ``x0`` at ``w0`` (a fixed point of ``P^n``, or
        close to one) in the direction of increasing (``+1``) or decreasing (``-1``) w until
        it leaves ``[w_min, w_max]``."""

        x, J, hist = newton_fixed_point(self.prm, w0, x0, self.n, self.n_min, self.tol)
        u = np.array([x[0], x[1], w0 / self.ws])
        _, J, A = self.system(u)
        tau = self.tangent(A, np.array([0.0, 0.0, float(direction)]))
        start = self.orbit(u, J)
        start.newton_residuals = hist
        us, Js, taus, dss, orbits = [u], [J], [tau], [], [start]
        seps = self.separations(u)
        # the orbit's other phase points at w0: returning to any of them closes the branch
        images = [u]
        xi = u[:2].copy()
        for _ in range(self.n - 1):
            xi, _, _ = iterate_map(xi, self.prm, w0, steps_per_period(w0, self.n_min), 1,
                                   RK4_A, RK4_B, RK4_C)
            images.append(np.array([xi[0], xi[1], u[2]]))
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
            if np.max(np.abs(u[:2])) > self.x_bound:
                # e.g. an unstable branch growing without bound towards a linear resonance
                reason = "amplitude_bound"
                break
            if len(us) > 8 and min(np.linalg.norm(u - im) for im in images) < ds_try:
                reason = "closed_loop"
                break
            if self.n > 1:
                d = self.collapsed(u, seps)
                seps = self.separations(u)
                if d:
                    # merged with a period-d orbit (at its period doubling, a branch point of
                    # P^n): the last step may have crossed onto the period-d branch, drop it
                    for lst in (us, Js, taus, dss, orbits):
                        lst.pop()
                    reason = f"reached_period_{d}"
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
        """The test function that changes sign between two orbits, if any.  Values within
        rounding of zero count as no sign: on an affine (always-in-contact) stretch a period-2n
        family sits exactly at a period doubling with a multiplier of P^2n exactly 1."""
        fa, pa, ta, ca = crossing_functions(Ja)
        fb, pb, tb, cb = crossing_functions(Jb)

        def flips(a, b):
            return a * b < 0.0 and min(abs(a), abs(b)) > TEST_NOISE

        if flips(fa, fb):
            return "fold"
        if flips(pa, pb):
            return "period_doubling"
        if flips(ta, tb) and ca and cb:
            return "torus"
        return None

    def locate(self, kind: str, u0, tau0, ds: float, J0, J1, max_iter: int = 40):
        """Root of the ``kind`` test function on the arclength between two neighbouring orbits:
        corrected points ``u(s)`` on the hyperplanes ``tau0 . (u - u0 - s tau0) = 0``, Illinois
        secant on ``s`` in ``(0, ds)``."""
        k = BIFURCATION_TYPES.index(kind)
        fa, fb = crossing_functions(J0)[k], crossing_functions(J1)[k]
        a, b = 0.0, ds
        best = None
        side = 0
        for _ in range(max_iter):
            s = illinois_point(a, fa, b, fb)
            step = self.correct(u0 + s * tau0, tau0)
            if step is None:
                return best
            u, J, _, _ = step
            best = self.orbit(u, J)
            f = crossing_functions(J)[k]
            if abs(f) < 1e-14 or b - a < 1e-10 * ds:
                break
            a, fa, b, fb, side = illinois_update(s, f, a, fa, b, fb, side)
        return best



def bordered_newton_step(A, residual, tangent, offset):
    """The Newton step of a pseudo-arclength corrector: ``A`` (the residual's Jacobian) bordered by
    the ``tangent`` row, whose equation keeps the point on the hyperplane through the predictor
    (``offset`` = point - predictor).  None where the bordered matrix is singular."""
    M = np.vstack([A, tangent])
    rhs = -np.concatenate([residual, [np.dot(tangent, offset)]])
    try:
        return np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return None


def illinois_point(a, fa, b, fb):
    """The next trial point of the Illinois method in ``[a, b]``: the secant's root, or the middle
    where the secant is flat or leaves the bracket."""
    s = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
    return s if a < s < b else 0.5 * (a + b)


def illinois_update(s, f, a, fa, b, fb, side):
    """One bracket update of the Illinois (modified regula falsi) method: ``s`` with value ``f``
    replaces the end of ``[a, b]`` of its sign; the kept end's value is halved when the same end
    is replaced twice running (``side``), which keeps the convergence superlinear."""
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
    return a, fa, b, fb, side

# -- all branches of a frequency interval -----------------------------------------------------
@dataclass
class BranchSet:
    """The periodic-orbit branches of one load case over ``[w_min, w_max]``.

    ``to_dataframe()`` is the plotting table (one row per orbit; ``segment`` numbers the runs of
    equal stability inside a branch, so stable parts draw solid and unstable ones dashed);
    ``bifurcation_frame()`` lists the located bifurcations; ``to_dict()`` is the JSON schema of
    ``hypoid branches``; ``to_dataset()`` the netCDF one.
    """

    branches: list
    case: object
    w_min: float
    w_max: float
    sweep: object = None

    @property
    def bifurcations(self) -> list:
        out = []
        for i, b in enumerate(self.branches):
            for bif in b.bifurcations:
                bif.branch = i
                dup = any(o.type == bif.type and abs(o.w - bif.w) < 1e-6
                          and abs(o.orbit.fd_std - bif.orbit.fd_std) < 1e-6 for o in out)
                if not dup:
                    out.append(bif)
        return sorted(out, key=lambda b: (b.orbit.n_periods, b.w))

    def folds(self) -> list:
        """Located fold frequencies, ascending."""
        return sorted(b.w for b in self.bifurcations if b.type == "fold")

    def unreached(self, result=None) -> list:
        """Stable responses no branch of ``result`` (default: the seeding sweep) shows:
        :func:`hypoid.analysis.coexistence.unreached_responses`."""

        return unreached_responses(self, result)

    def to_dataframe(self):

        rows = []
        for i, b in enumerate(self.branches):
            seg, prev = -1, None
            for k, o in enumerate(b.points):
                if o.stable != prev:
                    seg, prev = seg + 1, o.stable
                mu = o.multipliers
                rows.append({"branch": i, "point": k, "segment": seg, "n_periods": o.n_periods,
                             "w": o.w, "fd_std": o.fd_std, "fd_mean": o.fd_mean, "fd_min": o.fd_min,
                             "fd_max": o.fd_max, "p_min": o.p_min, "p_max": o.p_max,
                             "impact": o.impact.name, "stable": o.stable,
                             "mu1_re": mu[0].real, "mu1_im": mu[0].imag, "mu2_re": mu[1].real,
                             "mu2_im": mu[1].imag, "mu_max": float(np.abs(mu[0])),
                             "p0": o.x[0], "v0": o.x[1]})
        return pd.DataFrame(rows)

    def bifurcation_frame(self):

        cols = ["type", "w", "fd_std", "fd_mean", "branch", "n_periods"]
        return pd.DataFrame([{c: b.to_dict()[c] for c in cols} for b in self.bifurcations], columns=cols)

    def to_dict(self) -> dict:
        keys = ("w", "fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max", "impact",
                "stable", "multipliers", "p0", "v0")
        return {
            "load": float(self.case.tp), "zeta": float(self.case.zeta),
            "w_min": float(self.w_min), "w_max": float(self.w_max),
            "branches": [{"n_periods": b.n_periods, "stop_reason": b.stop_reason,
                          "points": [{k: o.to_dict()[k] for k in keys} for o in b.points]}
                         for b in self.branches],
            "bifurcations": [b.to_dict() for b in self.bifurcations],
            # stable orbits that neither seeding sweep shows (coexisting, unconnected responses)
            "unreached": [r.to_dict() for r in self.unreached()],
        }

    def to_dataset(self):

        df = self.to_dataframe()
        bf = self.bifurcation_frame()
        ds = xr.Dataset.from_dataframe(df.rename_axis("orbit"))
        ds["stable"] = ds["stable"].astype("int8")
        ds["impact"] = ds["impact"].astype(str)
        for c in bf.columns:
            ds[f"bifurcation_{c}"] = ("bifurcation", bf[c].to_numpy().astype(str if c == "type" else float))
        ds.attrs.update({"load": float(self.case.tp), "zeta": float(self.case.zeta),
                         "w_min": float(self.w_min), "w_max": float(self.w_max),
                         "title": "hypoid periodic-orbit branches (shooting + pseudo-arclength continuation)"})
        return ds

    def save(self, path) -> None:
        """Write ``.json`` (the CLI schema) or ``.nc`` (netCDF)."""

        path = Path(path)
        if path.suffix.lower() == ".json":
            path.write_text(json.dumps(self.to_dict()) + "\n")
        elif path.suffix.lower() == ".nc":
            self.to_dataset().to_netcdf(path)
        else:
            raise ValidationError("path", f"unknown file type {path.suffix!r}; use .json or .nc")


def _covers(branch: Branch, w: float, images: list) -> bool:
    """True if the branch passes through one of the phase points ``images`` of an orbit at ``w``
    (linear interpolation between neighbouring orbits, tolerance the local point spacing)."""
    pts = branch.points
    for a, b in zip(pts, pts[1:] if len(pts) > 1 else pts):
        lo, hi = min(a.w, b.w), max(a.w, b.w)
        if not lo - 1e-9 <= w <= hi + 1e-9:
            continue
        lam = 0.5 if hi - lo < 1e-12 else (w - a.w) / (b.w - a.w)
        xi = a.x + lam * (b.x - a.x)
        tol = 1e-3 * (1.0 + np.max(np.abs(xi))) + np.max(np.abs(b.x - a.x))
        if any(np.max(np.abs(xi - im)) <= tol for im in images):
            return True
    return False


def compute_branches(case, w_min: float, w_max: float, *, settings=None, seed_step: float | None = None,
                     max_period: int = 2, max_branches: int = 8, progress=None, cancelled=None,
                     **options) -> BranchSet:
    """All periodic-orbit branches reachable from the sweeps' steady states in ``[w_min, w_max]``.

    Up and down sweeps on a seed grid (step ``seed_step``, default 1/100 of the interval) give
    stable orbits of period 1..``max_period``.  The first seed is the up sweep's state at
    ``w_min``; every seed not already on a computed branch (of its period) is polished by
    shooting and continued both ways.  So coexisting branches, isolas and period-n branches the
    sweeps visit are all followed, with their unstable parts.  ``options`` go to
    :class:`Continuation`; ``progress(i, n)`` is called per seed.  ``cancelled()`` is asked per
    seed and continuation step; True raises :class:`~hypoid.analysis.cancellation.Cancelled`.
    """

    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    s = resolve_settings(settings)
    n_min = steps_of(s)
    prm = param_array(case)
    step = seed_step if seed_step is not None else max((w_max - w_min) / 100.0, 1e-4)
    grid = frequency_grid(w_min, w_max, step)
    sw = sweep(case, grid, direction="both", settings=s)
    ds = sw.dataset
    seeds = []
    for direction in ("up", "down"):
        sel = ds.sel(direction=direction)
        idx = range(grid.size) if direction == "up" else range(grid.size - 1, -1, -1)
        for i in idx:
            n = int(sel.period.values[i])
            if int(sel.converged.values[i]) and 1 <= n <= max_period:
                seeds.append((float(grid[i]), np.array([float(sel.end_p.values[i]), float(sel.end_v.values[i])]), n))
    branches: list = []
    for k, (w, x, n) in enumerate(seeds):
        check(cancelled)
        if progress is not None:
            progress(k, len(seeds))
        if len(branches) >= max_branches:
            break
        images = [x]
        for _ in range(n - 1):
            images.append(iterate_map(images[-1], prm, w, steps_per_period(w, n_min), 1, RK4_A, RK4_B, RK4_C)[0])
        if any(b.n_periods == n and _covers(b, w, images) for b in branches):
            continue
        cont = Continuation(prm, n_min, n, cancelled=cancelled, **options)
        try:
            orbit = shoot(case, w, x0=x, n_periods=n, settings=s)
            up = cont.run(orbit.x, w, w_min, w_max, +1)
            down = cont.run(orbit.x, w, w_min, w_max, -1) if w > w_min else None
        except ShootingError:  # e.g. a seed that is not periodic after all: skip it
            continue
        if down is not None:
            merged = Branch(points=down.points[:0:-1] + up.points,
                            bifurcations=down.bifurcations[::-1] + up.bifurcations, n_periods=n,
                            stop_reason=f"down: {down.stop_reason}; up: {up.stop_reason}")
        else:
            merged = up
            merged.stop_reason = f"up: {up.stop_reason}"
        branches.append(merged)
    return BranchSet(branches=branches, case=case, w_min=float(w_min), w_max=float(w_max), sweep=sw)
