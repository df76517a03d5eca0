"""Fold, period-doubling and back-side grazing curves: the shooting system with one more condition,
continued in (w, lambda).

The saddle-node points of the branch, continued in a second parameter on the shooting system
``P(x; w, lambda) - x = 0`` with the fold condition ``det(J - I) = 0`` (J the exact monodromy of
:mod:`hypoid.numerics.floquet`): 3 equations in ``(p0, v0, w, lambda)``.  The two folds of one
hysteresis loop are the two halves of one smooth curve; where it turns in lambda they meet, the
cusp.  Period-doubling curves are the same with ``det(J + I) = 0``.

Back-side grazing is the same shooting system with ``p_min + 1 = 0``: the (impacting) orbit's
in-step minimum over the period just touches the back flank, p = -1.  On one side of the curve
the orbit stays off the back side (single-sided impacts, S1), on the other it reaches it
(double-sided, D).  (The back-side analogue of the drive-side grazing curve -- an orbit in back
contact all period, max p = -1 -- does not exist for Tp > 0: the mean load keeps the mean of such
an orbit above p = -1, so its maximum is always above -1.)
"""
from __future__ import annotations

import numpy as np

from hypoid.analysis.continuation import compute_branches
from hypoid.analysis.exact_boundary.arclength import FD_REL, FD_X, Arclength, tangent
from hypoid.analysis.exact_boundary.curves import BoundaryCurve, Cusp
from hypoid.analysis.exact_boundary.parameter import ParameterPath
from hypoid.analysis.orbits import ShootingError
from hypoid.model.case import LoadCase
from hypoid.numerics.extrema import map_points
from hypoid.numerics.period_table import steps_per_period


#: The conditions appended to the shooting system, by curve kind.
KINDS = ("fold", "period_doubling", "back_grazing")


def _test_value(J: np.ndarray, pm: np.ndarray, kind: str) -> float:
    """The curve's condition at one period map: det(J - I) (fold), det(J + I) (period doubling)
    or p_min + 1 (back-side grazing: the orbit's in-step minimum just touches p = -1)."""
    if kind == "back_grazing":
        return float(pm[0] + 1.0)
    d = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    t = J[0, 0] + J[1, 1]
    return d - t + 1.0 if kind == "fold" else d + t + 1.0


class OrbitCurveSystem:
    """``F(u) = (P(x; w, lambda) - x, test)`` with ``u = (p0, v0, w, lambda)``.

    ``test`` is det(J - I) (fold), det(J + I) (period doubling) or p_min + 1 (back-side grazing,
    p_min the in-step Hermite minimum over the period of the orbit through ``x``).  The Jacobian:
    ``J - I`` exact (complex-step monodromy), dG/dw and dG/dlambda and the test function's
    gradient by central differences at the grid ``N = steps_per_period(w)`` of the base point (so
    the grid does not change inside a difference).
    """

    def __init__(self, path: ParameterPath, kind: str, n_min: int):
        if kind not in KINDS:
            raise ValueError(f"unknown curve kind {kind!r}; expected one of {KINDS}")
        self.path = path
        self.kind = kind
        self.n_min = int(n_min)
        self.evaluations = 0

    def _maps(self, X, prm, w, n):
        X = np.ascontiguousarray(X, dtype=float)
        self.evaluations += X.shape[0]
        out_x = np.empty((X.shape[0], 2))
        out_J = np.empty((X.shape[0], 2, 2))
        out_p = np.empty((X.shape[0], 2))
        map_points(X, prm, w, n, out_x, out_J, out_p)
        return out_x, out_J, out_p

    def _test(self, J, pm):
        return _test_value(J, pm, self.kind)

    def residual(self, u):
        """``F(u)`` alone (one period map): the chord iterations of the corrector."""
        w, lam = float(u[2]), float(u[3])
        n = steps_per_period(w, self.n_min)
        xe, J, pm = self._maps(np.asarray(u[:2], float)[None, :], self.path.prm(lam), w, n)
        if not (np.all(np.isfinite(xe)) and np.all(np.isfinite(J))):
            return None
        return np.array([xe[0, 0] - u[0], xe[0, 1] - u[1], self._test(J[0], pm[0])])

    def monodromy(self, u):
        w, lam = float(u[2]), float(u[3])
        n = steps_per_period(w, self.n_min)
        return self._maps(np.asarray(u[:2], float)[None, :], self.path.prm(lam), w, n)[1][0]

    def evaluate(self, u):
        """``(F, A, J)``: residual, 3x4 Jacobian and monodromy at ``u``."""
        x = np.asarray(u[:2], float)
        w, lam = float(u[2]), float(u[3])
        n = steps_per_period(w, self.n_min)
        prm = self.path.prm(lam)
        hx = FD_X * (1.0 + np.abs(x))
        X = np.array([x, x + [hx[0], 0.0], x - [hx[0], 0.0], x + [0.0, hx[1]], x - [0.0, hx[1]]])
        xs, Js, pms = self._maps(X, prm, w, n)
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(Js))):
            return None
        xe, J = xs[0], Js[0]
        tv = [self._test(Jk, pk) for Jk, pk in zip(Js, pms)]
        A = np.zeros((3, 4))
        A[:2, :2] = J - np.eye(2)
        A[2, 0] = (tv[1] - tv[2]) / (2.0 * hx[0])
        A[2, 1] = (tv[3] - tv[4]) / (2.0 * hx[1])
        dw = FD_REL * w
        (xp,), (Jp,), (pp,) = self._maps(x[None, :], prm, w + dw, n)
        (xm,), (Jm,), (pmm,) = self._maps(x[None, :], prm, w - dw, n)
        A[:2, 2] = (xp - xm) / (2.0 * dw)
        A[2, 2] = (self._test(Jp, pp) - self._test(Jm, pmm)) / (2.0 * dw)
        dl = FD_REL * max(abs(lam), 1e-2)
        (xp,), (Jp,), (pp,) = self._maps(x[None, :], self.path.prm(lam + dl), w, n)
        (xm,), (Jm,), (pmm,) = self._maps(x[None, :], self.path.prm(lam - dl), w, n)
        A[:2, 3] = (xp - xm) / (2.0 * dl)
        A[2, 3] = (self._test(Jp, pp) - self._test(Jm, pmm)) / (2.0 * dl)
        F = np.array([xe[0] - x[0], xe[1] - x[1], tv[0]])
        return F, A, J



def scale_for(u):
    # unknowns of comparable size: states in half-backlash units, w ~ 1, lambda by its value
    return np.array([max(1.0, abs(u[0])), max(1.0, abs(u[1])), 0.1, max(0.1 * abs(u[3]), 0.05)])


def orbit_labels(kind, J):
    """``(label, number)`` of a curve point from its monodromy ``J``: for a fold ``jump`` (the
    multiplier that is not +1 is inside the unit circle: a stable orbit meets a saddle, a jump the
    sweeps see) or ``unstable``, with that multiplier; for a period doubling ``stable`` /
    ``unstable`` by the multiplier that is not -1; for back-side grazing by the orbit's largest
    multiplier modulus, returned with it."""
    mu = np.linalg.eigvals(J)
    if kind == "back_grazing":
        biggest = float(np.max(np.abs(mu)))
        return ("stable" if biggest < 1.0 else "unstable"), biggest
    other = float(np.real(mu[np.argmax(np.abs(mu - 1.0))] if kind == "fold" else mu[np.argmax(np.abs(mu + 1.0))]))
    if kind == "fold":
        return ("jump" if abs(other) < 1.0 else "unstable"), other
    return ("stable" if abs(other) < 1.0 else "unstable"), other


class _Stop:
    """Stop rule of an orbit curve: frequency range, parameter range, amplitude, closed loop."""

    def __init__(self, path, w_min, w_max, start, scale, lam_range=None):
        self.path = path
        self.w_min, self.w_max = w_min, w_max
        self.start = start / scale
        self.lam_range = lam_range

    def __call__(self, u, zs):
        if not self.path.inside(u[3]):
            return ("left_table_range" if self.path.table_mesh else "parameter_bound")
        if self.lam_range is not None and not self.lam_range[0] <= u[3] <= self.lam_range[1]:
            return "left_parameter_interval"
        if not self.w_min <= u[2] <= self.w_max:
            return "left_frequency_interval"
        if np.max(np.abs(u[:2])) > 50.0:
            return "amplitude_bound"
        if len(zs) > 8 and np.linalg.norm(zs[-1] - self.start) < 0.5 * np.linalg.norm(zs[-1] - zs[-2]) + 1e-9:
            return "closed_loop"
        return ""


def continue_orbit_curve(path: ParameterPath, kind: str, u0, *, n_min: int = 256, w_min=0.05, w_max=3.0,
                         lam_range=None, max_points=200, ds=0.05, until_cusp=False, cancelled=None):
    """Follow the fold, period-doubling or back-side grazing curve through
    ``u0 = (p0, v0, w, lambda)`` both ways.

    Returns ``(curve, turns, system)``: a :class:`BoundaryCurve` ordered along the curve and the
    located turning points in lambda (:class:`Cusp`; for folds the cusps, for back-side grazing
    the extreme lambda of the back-side touch; none for period doublings).  ``until_cusp``: one way only, towards
    increasing lambda, ending just past the first turning point (what a critical value needs).
    ``cancelled``: see :class:`~hypoid.analysis.exact_boundary.arclength.Arclength`.
    """
    system = OrbitCurveSystem(path, kind, n_min)
    u0 = np.asarray(u0, float)
    scale = scale_for(u0)
    cont = Arclength(system, scale, ds=ds, ds_max=0.25, cancelled=cancelled)
    r = system.evaluate(u0)
    if r is None:
        raise ShootingError("the start of the curve is not a finite orbit")
    tau0 = tangent(r[1] * scale[None, :], None)
    halves = []
    signs = (+1.0, -1.0)
    if until_cusp:
        # only towards increasing lambda, and only up to the first turning point in lambda
        signs = (1.0 if tau0[3] >= 0 else -1.0,)
    for sgn in signs:
        base = _Stop(path, w_min, w_max, u0, scale, lam_range)

        def stop(u, zs, base=base):
            why = base(u, zs)
            if why or not until_cusp or len(zs) < 2:
                return why
            return "turned" if (zs[-1][3] - zs[-2][3]) < 0.0 else ""

        zs, taus, extras, reason = cont.run(u0 / scale, sgn * tau0, stop, max_points=max_points)
        halves.append((zs, taus, extras, reason))
    if until_cusp:
        halves.append(([halves[0][0][0]], [halves[0][1][0]], [halves[0][2][0]], "start"))
    (za, ta, ea, ra), (zb, tb, eb, rb) = halves
    zs = zb[:0:-1] + za
    taus = [-t for t in tb[:0:-1]] + ta
    Js = eb[:0:-1] + ea
    us = [z * scale for z in zs]
    labels, others = [], []
    for J in Js:
        lab, oth = orbit_labels(kind, J)
        labels.append(lab)
        others.append(oth)
    cusps = []
    if kind in ("fold", "back_grazing"):
        seen = "jump" if kind == "fold" else "stable"
        for i in range(len(zs) - 1):
            if taus[i][3] * taus[i + 1][3] < 0.0 and taus[i][3] != 0.0:
                # a turning point of the curve in lambda: for folds the cusp, for back-side
                # grazing the largest (or smallest) lambda at which the orbit touches p = -1
                ds_i = float(np.dot(taus[i], zs[i + 1] - zs[i]))
                best = cont.locate(zs[i], taus[i], ds_i, lambda z, t: t[3], s_tol=1e-4 * ds_i)
                if best is None:
                    continue
                uc = best[0] * scale
                if kind == "back_grazing" and uc[3] < max(us[i][3], us[i + 1][3]):
                    continue  # a lowest lambda of the back-side touch: not where it ends
                # observable: the cusp ends a jump the sweeps see (folds of stable orbits on
                # either side); the back-side touch is on a stable orbit
                obs = labels[i] == seen or labels[i + 1] == seen
                cusps.append(Cusp(w=float(uc[2]), value=float(uc[3]), p0=float(uc[0]), v0=float(uc[1]),
                                  observable=bool(obs)))
    U = np.array(us)
    curve = BoundaryCurve(kind=kind, parameter=path.parameter, w=U[:, 2], value=U[:, 3], label=labels,
                          p0=U[:, 0], v0=U[:, 1], other_multiplier=np.array(others),
                          stop_reason=f"one end: {rb}; other end: {ra}")
    return curve, cusps, system


def on_curve(curve: BoundaryCurve, w: float, lam: float, x) -> bool:
    """True if ``curve`` passes through the orbit ``x`` at (w, lam) (up to local spacing)."""
    P = np.column_stack([curve.p0, curve.v0, curve.w, curve.value])
    q = np.array([x[0], x[1], w, lam])
    sc = np.array([1.0, 1.0, 0.05, 0.05 * max(abs(lam), 0.1)])
    d = np.linalg.norm((P - q) / sc, axis=1)
    return bool(d.min() < 0.5)



def seed_bifurcations(case: LoadCase, w_min: float, w_max: float, settings=None, branches=None, cancelled=None):
    """Located folds and period doublings (period-1 orbits) of the case's branches:
    ``[(kind, u = (p0, v0, w, lambda-independent))]`` from :func:`compute_branches`."""

    bs = branches if branches is not None else compute_branches(case, w_min, w_max, settings=settings,
                                                                cancelled=cancelled)
    out = []
    for b in bs.bifurcations:
        if b.type in ("fold", "period_doubling") and b.orbit.n_periods == 1:
            out.append((b.type, b.orbit))
    return out, bs


def seed_back_grazing(branches) -> list:
    """Orbits next to a back-side touch on the period-1 branches: ``[(w, x)]`` interpolated
    where the orbits' in-step p_min crosses -1 between neighbouring points (the corrector then
    puts them on the curve p_min = -1)."""
    seeds = []
    for b in branches.branches:
        if b.n_periods != 1:
            continue
        g = np.array([o.p_min for o in b.points]) + 1.0
        for i in np.where(g[:-1] * g[1:] < 0.0)[0]:
            a, c = b.points[i], b.points[i + 1]
            f = g[i] / (g[i] - g[i + 1])
            seeds.append((float(a.w + f * (c.w - a.w)), a.x + f * (c.x - a.x)))
    return seeds


def seed_back_grazing_from_sweep(result) -> list:
    """As :func:`seed_back_grazing`, from an up/down sweep: where the p_min of neighbouring
    period-1 points (status 0) crosses -1, with the states ``end_p``, ``end_v`` at phase 0."""
    ds = result.dataset
    seeds = []
    for d in ds["direction"].values:
        sub = ds.sel(direction=d)
        w = sub["frequency"].values
        g = sub["p_min"].values + 1.0
        ok = (sub["status"].values == 0) & (sub["period"].values == 1)
        x = np.column_stack([sub["end_p"].values, sub["end_v"].values])
        for i in np.where((g[:-1] * g[1:] < 0.0) & ok[:-1] & ok[1:])[0]:
            f = g[i] / (g[i] - g[i + 1])
            seeds.append((float(w[i] + f * (w[i + 1] - w[i])), x[i] + f * (x[i + 1] - x[i])))
    return seeds

