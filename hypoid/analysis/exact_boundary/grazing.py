"""Grazing: where the always-in-contact (linear) orbit first touches the backlash zone.

While the teeth stay in contact (p >= 1 all period) the equation is linear and the response is the
linear orbit of :func:`hypoid.numerics.extrema.contact_orbit`.  Its boundary is ``p_min(w, lambda) = 1``
(in-step Hermite extremum), followed in (w, lambda) by pseudo-arclength; its envelope over w -- the
largest lambda on it -- is the grazing value lambda_g: above it the response is linear at every
frequency of the range.
"""
from __future__ import annotations

import math

import numpy as np

from hypoid.analysis.cancellation import check
from hypoid.analysis.exact_boundary.arclength import FD_REL, Arclength
from hypoid.analysis.exact_boundary.curves import BoundaryCurve
from hypoid.analysis.exact_boundary.parameter import ParameterPath
from hypoid.numerics.extrema import contact_orbit, contact_pmin_scan


class GrazingSystem:
    """``g(w, lambda) = p_min - 1`` of the drive-contact orbit, ``u = (w, lambda)``."""

    def __init__(self, path: ParameterPath, n_min: int):
        self.path = path
        self.n_min = int(n_min)
        self.buf = np.empty(7)
        self.evaluations = 0

    def orbit(self, w, lam):
        self.evaluations += 1
        contact_orbit(self.path.prm(lam), float(w), self.n_min, self.buf)
        return self.buf.copy()

    def g(self, w, lam) -> float:
        return float(self.orbit(w, lam)[0] - 1.0)

    def evaluate(self, u):
        w, lam = float(u[0]), float(u[1])
        g0 = self.g(w, lam)
        dw = FD_REL * w
        dl = FD_REL * max(abs(lam), 1e-2)
        A = np.array([[(self.g(w + dw, lam) - self.g(w - dw, lam)) / (2 * dw),
                       (self.g(w, lam + dl) - self.g(w, lam - dl)) / (2 * dl)]])
        return np.array([g0]), A, None

    def residual(self, u):
        return np.array([self.g(u[0], u[1])])



def _scan_grid(w_min, w_max, step=0.01):
    n = max(int(math.ceil((w_max - w_min) / step)), 2)
    return np.linspace(w_min, w_max, n + 1)


class GrazingEnvelope:
    """The grazing envelope: the largest lambda on the grazing curve over ``[w_min, w_max]``.

    At that point (w_g, lambda_g) the contact orbit's p_min is 1 and stationary in w:
    ``F = (p_min - 1, dp_min/dw) = 0``, solved by Newton (derivatives by central differences
    of the Hermite p_min, which is smooth there).  Candidates come from one scan over w (step
    0.01) at the first lambda: the deepest local minima of p_min.  For a series of cases
    (e.g. zeta after zeta) the candidates are carried over, each Newton starting from the last
    solution, so only the first case pays for the scan.
    """

    H_W = 1e-4

    def __init__(self, gs: GrazingSystem, w_min, w_max):
        self.gs = gs
        self.w_min, self.w_max = w_min, w_max
        self.grid = _scan_grid(w_min, w_max)
        self.candidates = None  # list of (w, lam)

    def scan(self, lam):
        """p_min over the scan grid at ``lam`` (one jitted call)."""
        prm = self.gs.path.prm(lam)
        out = np.empty((self.grid.size, 2))
        contact_pmin_scan(prm, self.grid, self.gs.n_min, out)
        self.gs.evaluations += self.grid.size
        return out[:, 0]

    def _p(self, w, lam):
        return float(self.gs.orbit(w, lam)[0])

    def newton(self, w, lam, max_iter=12):
        """(w_g, lam_g) from a start near it, or None."""
        h = self.H_W
        lo, hi = self.gs.path.bounds
        for _ in range(max_iter):
            k = FD_REL * 100 * max(abs(lam), 1e-2)
            P = np.array([[self._p(w + i * h, lam + j * k) for j in (-1, 0, 1)] for i in (-1, 0, 1)])
            F1 = P[1, 1] - 1.0
            F2 = (P[2, 1] - P[0, 1]) / (2 * h)
            a11 = F2
            a12 = (P[1, 2] - P[1, 0]) / (2 * k)
            a21 = (P[2, 1] - 2 * P[1, 1] + P[0, 1]) / (h * h)
            a22 = ((P[2, 2] - P[0, 2]) - (P[2, 0] - P[0, 0])) / (4 * h * k)
            det = a11 * a22 - a12 * a21
            if det == 0.0 or not np.isfinite(det):
                return None
            dw = -(a22 * F1 - a12 * F2) / det
            dl = -(-a21 * F1 + a11 * F2) / det
            # keep the step modest: far from the solution the quadratic model is poor
            dw = float(np.clip(dw, -0.02, 0.02))
            dl = float(np.clip(dl, -0.2 * max(abs(lam), 0.05), 0.2 * max(abs(lam), 0.05)))
            w, lam = w + dw, lam + dl
            if lam > hi + 0.05 * max(abs(hi), 1.0):
                return "above"
            if not (self.w_min <= w <= self.w_max) or lam < lo - 0.5 * max(abs(lo), 0.05):
                return None
            if abs(dw) < 1e-9 and abs(dl) < 1e-10 * max(1.0, abs(lam)):
                return w, lam
        return (w, lam) if abs(F1) < 1e-9 else None

    def _start(self, lam0):
        from scipy.optimize import brentq

        p = self.scan(lam0)
        idx = [i for i in range(p.size) if (i == 0 or p[i] <= p[i - 1]) and (i == p.size - 1 or p[i] <= p[i + 1])]
        idx = sorted(idx, key=lambda i: p[i])[:3]
        lo, hi = self.gs.path.bounds
        cands = []
        for i in idx:
            wc = float(self.grid[i])
            glo, ghi = self.gs.g(wc, lo), self.gs.g(wc, hi)
            if glo * ghi > 0.0:
                cands.append((wc, lo if glo > 0 else hi, "below_range" if glo > 0 else "above_range"))
                continue
            cands.append((wc, brentq(lambda l: self.gs.g(wc, l), lo, hi, xtol=1e-10), ""))
        return cands

    def solve(self, lam0):
        """``(lambda_g, w_g, reason)`` for the current system (``lam0``: where to scan first)."""
        lo, hi = self.gs.path.bounds
        if self.candidates is None:
            starts = self._start(lam0)
            # lambda_g is the largest grazing value over w: one frequency still impacting at the
            # top of the range is enough (a shallower minimum elsewhere may have a root in range)
            if any(r == "above_range" for _, _, r in starts):
                return math.nan, math.nan, "above_range"
            if starts and all(r == "below_range" for _, _, r in starts):
                return math.nan, math.nan, "below_range"
            starts = [(w, l) for w, l, r in starts if not r]
        else:
            starts = self.candidates
        sols = []
        above = False
        for w, lam in starts:
            r = self.newton(w, lam)
            if r == "above":
                above = True
                sols.append((w, lam))  # keep tracking it from its last in-range solution
            elif r is not None:
                sols.append(r)
            elif self.candidates is not None:
                # lost a carried-over candidate: start afresh from a scan
                self.candidates = None
                return self.solve(lam0)
        self.candidates = sols or None
        if above:
            return math.nan, math.nan, "above_range"
        if not sols:
            return math.nan, math.nan, "grazing envelope not converged"
        w, lam = max(sols, key=lambda t: t[1])
        if lam > hi + 1e-12:
            return math.nan, math.nan, "above_range"
        if lam < lo - 1e-12:
            return math.nan, math.nan, "below_range"
        return float(lam), float(w), ""


def grazing_value(path: ParameterPath, w_min: float, w_max: float, *, n_min=256, envelope=None):
    """The grazing envelope lambda_g: above it the contact orbit keeps p >= 1 at every w.

    Returns ``(lambda_g, w_g, reason)``; NaN with a reason when the parameter range does not
    hold it (``below_range``: linear everywhere already at the lower end; ``above_range``: still
    impacting at the upper end).  ``envelope``: a :class:`GrazingEnvelope` carried over from a
    neighbouring case (its candidates seed the Newton solves).
    """
    env = envelope if envelope is not None else GrazingEnvelope(GrazingSystem(path, n_min), w_min, w_max)
    return env.solve(min(max(path.value0, path.bounds[0]), path.bounds[1]))


def grazing_curve(path: ParameterPath, w_min: float, w_max: float, *, n_min=256, max_points=400, cancelled=None):
    """The grazing curve ``p_min(w, lambda) = 1`` over ``[w_min, w_max]`` by pseudo-arclength.

    Starts at the first frequency where the parameter range brackets the root; a piece that
    leaves the range stops there and the next piece starts where it re-enters.  ``cancelled()``
    is asked per scanned frequency and arclength step; True raises
    :class:`~hypoid.analysis.cancellation.Cancelled`.
    """
    from scipy.optimize import brentq

    gs = GrazingSystem(path, n_min)
    lo, hi = path.bounds
    curves = []
    w = w_min
    grid = _scan_grid(w_min, w_max, 0.02)

    def root_at(wx):
        glo, ghi = gs.g(wx, lo), gs.g(wx, hi)
        if glo * ghi > 0.0:
            return None
        return brentq(lambda l: gs.g(wx, l), lo, hi, xtol=1e-12)

    i = 0
    while i < grid.size:
        check(cancelled)
        w = grid[i]
        lam = root_at(w)
        if lam is None:
            i += 1
            continue
        u0 = np.array([w, lam])
        scale = np.array([0.1, max(0.1 * abs(lam), 0.05)])
        cont = Arclength(gs, scale, ds=0.05, ds_max=0.3, min_cos=0.98, cancelled=cancelled)

        def stop(u, zs):
            if not path.inside(u[1]):
                return "left_table_range" if path.table_mesh else "parameter_bound"
            if u[0] > w_max:
                return "reached_w_max"
            if u[0] < w_min:
                return "reached_w_min"
            return ""

        zs, _, _, reason = cont.run(u0 / scale, np.array([1.0, 0.0]), stop, max_points=max_points)
        U = np.array([z * scale for z in zs])
        # clip the last point back into the intervals (it triggered the stop)
        keep = (U[:, 0] >= w_min - 1e-12) & (U[:, 0] <= w_max + 1e-12) & np.array([path.inside(x) for x in U[:, 1]])
        U = U[keep]
        t_touch = [gs.orbit(a, b)[1] for a, b in U]
        curves.append(BoundaryCurve(kind="grazing", parameter=path.parameter, w=U[:, 0], value=U[:, 1],
                                    label=["drive"] * len(U), stop_reason=f"start: w = {w:.4g}; end: {reason}",
                                    other_multiplier=np.array(t_touch)))
        if reason in ("reached_w_max", "max_points", "step_too_small") or U.size == 0:
            break
        # continue the scan beyond the end of this piece
        i = int(np.searchsorted(grid, U[:, 0].max() + 0.02))
    return curves, gs
