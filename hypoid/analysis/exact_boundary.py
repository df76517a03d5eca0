"""The exact boundary between linear response, impacts and jumps (issue #16).

The paper asks where the response stops being linear and where it starts to jump.  Both answers
are curves of the periodic-orbit problem of the sweeps' RK4 period map, computed here exactly
(to the map's rounding, not to a sweep's grid):

* **Grazing** (linear -> impacting).  While the teeth stay in contact (p >= 1 all period) the
  equation is linear and the response is the linear orbit of :func:`hypoid.numerics.extrema.contact_orbit`.
  Its boundary is ``p_min(w, lambda) = 1`` (in-step Hermite extremum).  The curve is followed in
  (w, lambda) by pseudo-arclength; its envelope over w -- the largest lambda on it -- is the
  grazing value lambda_g: above it the response is linear at every frequency of the range.
* **Folds** (impacting -> jumping).  The saddle-node points of the branch, continued in a second
  parameter on the shooting system ``P(x; w, lambda) - x = 0`` with the fold condition
  ``det(J - I) = 0`` (J the exact monodromy of :mod:`hypoid.floquet`): 3 equations in
  ``(p0, v0, w, lambda)``, a curve followed by pseudo-arclength.  The two folds of one hysteresis
  loop are the two halves of one smooth curve; where it turns in lambda they meet, the cusp, and
  the jump disappears: its lambda is the exact critical value (Tp* for lambda = Tp).
  Period-doubling curves are the same with ``det(J + I) = 0``.

``lambda`` is ``tp`` (by default with the table's load-dependent mesh for a case that comes from
a mesh table, or the case's own mesh held fixed), ``zeta``, ``eta`` or ``coast_ratio``.

Entry points: :func:`boundary_curves` (all curves of one case over a frequency range),
:func:`critical_load` / :func:`critical_loads` (Tp* and the grazing load against zeta, by
continuing the cusp itself in zeta) and :func:`critical_damping` (zeta* at a fixed load).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from hypoid.analysis.continuation import (bordered_newton_step, compute_branches, illinois_point,
                                          illinois_update)
from hypoid.analysis.jumps import hysteresis_intervals
from hypoid.analysis.orbits import ShootingError
from hypoid.analysis.orbits import steps_of as _steps
from hypoid.model import layout as eq
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.model.tables import default_table
from hypoid.numerics.extrema import contact_orbit, contact_pmin_scan, map_points
from hypoid.numerics.steady import steps_per_period
from hypoid.solve.settings import resolve_settings
from hypoid.solve.sweep import frequency_grid, sweep

PARAMETERS = ("tp", "zeta", "eta", "coast_ratio")
#: Largest value a fixed-mesh parameter may take (a curve reaching it stops and says so).
PARAMETER_CAPS = {"tp": (1e-3, 50.0), "zeta": (1e-4, 1.0), "eta": (1e-3, 100.0), "coast_ratio": (1e-3, 10.0)}
#: Relative steps of the central differences in w and lambda, and the absolute one in x.
FD_REL = 1e-6
FD_X = 1e-6
#: Newton tolerance of the curve correctors (max |residual|, scaled).
CURVE_TOL = 1e-10
MAX_CORRECTOR = 10
#: Grazing: |p_min - 1| below this counts as on the curve.
GRAZE_TOL = 1e-10


# ---------------------------------------------------------------------------------------------
# the parameter
# ---------------------------------------------------------------------------------------------
def _mesh_matches_table(case: LoadCase, table) -> bool:
    """True if ``case``'s mesh is the table's mesh at ``case.tp`` (a case from the table)."""
    try:
        ref = LoadCase.from_table(case.tp, zeta=case.zeta, table=table, extrapolate=False)
    except ValidationError:
        return False
    a, b = case.to_array(), ref.to_array()
    return a.shape == b.shape and bool(np.allclose(a[eq.ETA:], b[eq.ETA:], rtol=0, atol=1e-12)
                                       ) and a[eq.COAST_RATIO] == 1.0 and a[eq.DAMPING_MODEL] == 0.0


class ParameterPath:
    """The kernels' parameter array as a function of one case parameter ``lambda``.

    ``tp`` with ``fixed_mesh=False`` follows the mesh table (PCHIP in load, as
    :meth:`LoadCase.from_table`): eta and every harmonic move with Tp, and lambda is confined to
    the table's load range unless ``extrapolate``.  Otherwise only the one entry changes.
    ``fixed_mesh=None`` picks the table reading for a case whose mesh is the table's at its Tp.
    """

    def __init__(self, case: LoadCase, parameter: str = "tp", *, fixed_mesh: bool | None = None,
                 table=None, extrapolate: bool = False):

        if not isinstance(case, LoadCase):
            raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
        if parameter not in PARAMETERS:
            raise ValidationError("parameter", f"unknown parameter {parameter!r}; expected one of {list(PARAMETERS)}")
        self.case = case
        self.parameter = parameter
        self.table = default_table() if table is None else table
        self.extrapolate = bool(extrapolate)
        self.base = case.to_array()
        self.index = {"tp": eq.TP, "zeta": eq.ZETA, "eta": eq.ETA, "coast_ratio": eq.COAST_RATIO}[parameter]
        if fixed_mesh is None:
            fixed_mesh = not (parameter == "tp" and _mesh_matches_table(case, self.table))
        if parameter == "tp" and not fixed_mesh and not _mesh_matches_table(case, self.table):
            raise ValidationError("fixed_mesh", "the case's mesh is not the table's at its load: "
                                                "vary Tp with fixed_mesh=True (or use LoadCase.from_table)")
        self.table_mesh = parameter == "tp" and not fixed_mesh
        lo, hi = PARAMETER_CAPS[parameter]
        if self.table_mesh and not self.extrapolate:
            lo, hi = self.table.tp_range
        self.bounds = (float(lo), float(hi))
        self.value0 = float(self.base[self.index])
        if self.table_mesh:
            nh = int(self.base[eq.NHARM])
            # the prm entries the table fills: (index, column, is_amplitude)
            self._cols = [(eq.ETA, "eta", False)]
            for qi, q in enumerate(eq.QUANTITIES):
                for n in range(1, nh + 1):
                    i = eq.harmonic_offset(qi, n, nh)
                    self._cols.append((i, f"{q}_a{n}", True))
                    self._cols.append((i + 1, f"{q}_phase{n}_pi", False))
            self._idx = np.array([c[0] for c in self._cols])
            self._amp = np.array([c[2] for c in self._cols])
            # all the table's PCHIP pieces in one piecewise polynomial (same breakpoints, the
            # coefficients stacked): one evaluation per call instead of one per column
            from scipy.interpolate import PPoly

            self._const = np.array([self.table.value(c[1], self.value0) for c in self._cols])
            interp = getattr(self.table, "_interp", {})
            self._var = np.array([interp.get(c[1]) is not None for c in self._cols])
            self._ppoly = None
            if self._var.any():
                polys = [interp[c[1]] for c in self._cols if interp.get(c[1]) is not None]
                coef = np.stack([p.c for p in polys], axis=-1)
                self._ppoly = PPoly(coef, polys[0].x, extrapolate=True)

    @property
    def mode(self) -> str:
        """``table`` (load-dependent mesh) or ``fixed`` (the case's mesh held fixed)."""
        return "table" if self.table_mesh else "fixed"

    def inside(self, value: float) -> bool:
        lo, hi = self.bounds
        return lo - 1e-12 <= value <= hi + 1e-12

    def prm(self, value: float) -> np.ndarray:
        """The parameter array at ``lambda = value`` (no range check: see :meth:`inside`)."""
        out = self.base.copy()
        out[self.index] = value
        if self.table_mesh:
            # the same PCHIP values as MeshTable.mesh_at (amplitudes clipped at 0), without
            # building param objects: this runs a few times per Newton iteration
            vals = self._const.copy()
            if self._ppoly is not None:
                vals[self._var] = self._ppoly(value)
            out[self._idx] = np.where(self._amp, np.maximum(vals, 0.0), vals)
        return out

    def case_at(self, value: float) -> LoadCase:
        if self.table_mesh:
            return LoadCase.from_table(value, zeta=self.case.zeta, table=self.table, extrapolate=True)
        return self.case.copy(**{self.parameter: float(value)})

    def describe(self) -> str:
        if self.parameter == "tp":
            return ("Tp with the table's load-dependent mesh" if self.table_mesh
                    else "Tp with the case's mesh held fixed")
        return self.parameter


# ---------------------------------------------------------------------------------------------
# systems: shooting + fold / period-doubling condition, and grazing
# ---------------------------------------------------------------------------------------------
def _test_value(J: np.ndarray, kind: str) -> float:
    d = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    t = J[0, 0] + J[1, 1]
    return d - t + 1.0 if kind == "fold" else d + t + 1.0


class OrbitCurveSystem:
    """``F(u) = (P(x; w, lambda) - x, test(J))`` with ``u = (p0, v0, w, lambda)``.

    ``test`` is det(J - I) (fold) or det(J + I) (period doubling).  The Jacobian: ``J - I``
    exact (complex-step monodromy), dG/dw and dG/dlambda and the test function's gradient by
    central differences at the grid ``N = steps_per_period(w)`` of the base point (so the grid
    does not change inside a difference).
    """

    def __init__(self, path: ParameterPath, kind: str, n_min: int):
        self.path = path
        self.kind = kind
        self.n_min = int(n_min)
        self.evaluations = 0

    def _maps(self, X, prm, w, n):
        X = np.ascontiguousarray(X, dtype=float)
        self.evaluations += X.shape[0]
        out_x = np.empty((X.shape[0], 2))
        out_J = np.empty((X.shape[0], 2, 2))
        map_points(X, prm, w, n, out_x, out_J)
        return out_x, out_J

    def residual(self, u):
        """``F(u)`` alone (one period map): the chord iterations of the corrector."""
        w, lam = float(u[2]), float(u[3])
        n = steps_per_period(w, self.n_min)
        xe, J = self._maps(np.asarray(u[:2], float)[None, :], self.path.prm(lam), w, n)
        if not (np.all(np.isfinite(xe)) and np.all(np.isfinite(J))):
            return None
        return np.array([xe[0, 0] - u[0], xe[0, 1] - u[1], _test_value(J[0], self.kind)])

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
        xs, Js = self._maps(X, prm, w, n)
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(Js))):
            return None
        xe, J = xs[0], Js[0]
        tv = [_test_value(Jk, self.kind) for Jk in Js]
        A = np.zeros((3, 4))
        A[:2, :2] = J - np.eye(2)
        A[2, 0] = (tv[1] - tv[2]) / (2.0 * hx[0])
        A[2, 1] = (tv[3] - tv[4]) / (2.0 * hx[1])
        dw = FD_REL * w
        (xp,), (Jp,) = self._maps(x[None, :], prm, w + dw, n)
        (xm,), (Jm,) = self._maps(x[None, :], prm, w - dw, n)
        A[:2, 2] = (xp - xm) / (2.0 * dw)
        A[2, 2] = (_test_value(Jp, self.kind) - _test_value(Jm, self.kind)) / (2.0 * dw)
        dl = FD_REL * max(abs(lam), 1e-2)
        (xp,), (Jp,) = self._maps(x[None, :], self.path.prm(lam + dl), w, n)
        (xm,), (Jm,) = self._maps(x[None, :], self.path.prm(lam - dl), w, n)
        A[:2, 3] = (xp - xm) / (2.0 * dl)
        A[2, 3] = (_test_value(Jp, self.kind) - _test_value(Jm, self.kind)) / (2.0 * dl)
        F = np.array([xe[0] - x[0], xe[1] - x[1], tv[0]])
        return F, A, J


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


# ---------------------------------------------------------------------------------------------
# pseudo-arclength continuation of k equations in k + 1 unknowns
# ---------------------------------------------------------------------------------------------
def _tangent(A, previous):
    """Unit null vector of the k x (k+1) ``A``, oriented like ``previous``."""
    _, _, vt = np.linalg.svd(A)
    t = vt[-1]
    if previous is not None and np.dot(t, previous) < 0.0:
        t = -t
    return t / np.linalg.norm(t)


class Arclength:
    """Keller's pseudo-arclength on ``system.evaluate(u) -> (F, A, extra)`` in scaled unknowns
    ``z = u / scale``: predict along the tangent, correct by Newton on ``F = 0`` plus
    ``tau . (z - z_pred) = 0``.  Turning points of the curve in any coordinate are passed."""

    def __init__(self, system, scale, *, ds=0.02, ds_min=1e-4, ds_max=0.2, min_cos=0.97):
        self.system = system
        self.scale = np.asarray(scale, float)
        self.ds, self.ds_min, self.ds_max, self.min_cos = ds, ds_min, ds_max, min_cos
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
        tau = _tangent(A, tau0)
        zs, taus, extras = [z], [tau], [extra]
        ds = self.ds
        reason = "max_points"
        while len(zs) < max_points:
            step = self.correct(z + ds * tau, tau)
            ok = step is not None
            if ok:
                z_new, A_new, extra_new, it = step
                tau_new = _tangent(A_new, tau)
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
                        t_h = _tangent(step[1], tau)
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
        tb = _tangent(r[1], tau0)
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
            t = _tangent(r[1], tau0)
            f = value(r[0], t)
            best = (r[0], t, r[2])
            if abs(f) < tol or b - a < s_tol:
                break
            a, fa, b, fb, side = illinois_update(s, f, a, fa, b, fb, side)
        return best


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------
@dataclass
class BoundaryCurve:
    """One curve in (w, lambda): ``kind`` is ``grazing``, ``fold`` or ``period_doubling``.

    Per point: ``w``, ``value`` (lambda), the orbit's phase-0 state ``p0``, ``v0`` (folds/PD),
    ``other_multiplier`` (folds/PD: the multiplier that is not +-1; grazing: the touching time
    within the period, ``t_touch`` in JSON), and ``label``: for a fold, ``jump`` when the other
    multiplier is inside the unit circle (the fold joins a stable orbit and a saddle: a jump the
    sweeps see) or ``unstable`` (between unstable orbits: no jump); for a period doubling,
    ``stable`` / ``unstable`` likewise; for grazing ``drive`` (p_min = 1 of the contact orbit).
    ``stop_reason`` says why each end of the curve ends.
    """

    kind: str
    parameter: str
    w: np.ndarray
    value: np.ndarray
    label: list
    p0: np.ndarray = None
    v0: np.ndarray = None
    other_multiplier: np.ndarray = None
    stop_reason: str = ""

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "parameter": self.parameter, "w": [float(x) for x in self.w],
             "value": [float(x) for x in self.value], "label": list(self.label),
             "stop_reason": self.stop_reason}
        if self.p0 is not None:
            d["p0"] = [float(x) for x in self.p0]
            d["v0"] = [float(x) for x in self.v0]
        if self.other_multiplier is not None:
            # grazing curves keep the touching time in this slot (no multiplier there)
            key = "t_touch" if self.kind == "grazing" else "other_multiplier"
            d[key] = [float(x) for x in self.other_multiplier]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "BoundaryCurve":
        arr = (lambda k: None if k not in d else np.asarray(d[k], float))
        return cls(kind=d["kind"], parameter=d["parameter"], w=arr("w"), value=arr("value"),
                   label=list(d["label"]), p0=arr("p0"), v0=arr("v0"),
                   other_multiplier=arr("t_touch" if d["kind"] == "grazing" else "other_multiplier"),
                   stop_reason=d.get("stop_reason", ""))


@dataclass
class Cusp:
    """Where the two folds of a hysteresis loop meet: the jump ends at ``value``."""

    w: float
    value: float
    p0: float
    v0: float
    observable: bool

    def to_dict(self) -> dict:
        return {"w": float(self.w), "value": float(self.value), "p0": float(self.p0),
                "v0": float(self.v0), "observable": bool(self.observable)}


@dataclass
class BoundaryCurves:
    """The exact boundary curves of one case over ``[w_min, w_max]`` in ``parameter``.

    ``critical`` is the largest lambda of an observable cusp (above it no jump: Tp* for
    ``tp``, zeta* for ``zeta``); ``grazing_value`` the grazing envelope lambda_g (above it the
    response is linear at every frequency of the range) with its frequency ``grazing_w``.
    """

    parameter: str
    mode: str
    case: LoadCase
    w_min: float
    w_max: float
    curves: list = field(default_factory=list)
    cusps: list = field(default_factory=list)
    grazing_value: float = math.nan
    grazing_w: float = math.nan
    notes: list = field(default_factory=list)

    @property
    def critical(self) -> float:
        vals = [c.value for c in self.cusps if c.observable]
        return max(vals) if vals else math.nan

    @property
    def critical_w(self) -> float:
        obs = [c for c in self.cusps if c.observable]
        return max(obs, key=lambda c: c.value).w if obs else math.nan

    def of_kind(self, kind: str) -> list:
        return [c for c in self.curves if c.kind == kind]

    @property
    def grazing(self) -> list:
        return self.of_kind("grazing")

    @property
    def folds(self) -> list:
        return self.of_kind("fold")

    @property
    def period_doublings(self) -> list:
        return self.of_kind("period_doubling")

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "mode": self.mode, "case": self.case.to_dict(),
                "w_min": float(self.w_min), "w_max": float(self.w_max),
                "critical": _num(self.critical), "critical_w": _num(self.critical_w),
                "grazing_value": _num(self.grazing_value), "grazing_w": _num(self.grazing_w),
                "cusps": [c.to_dict() for c in self.cusps],
                "curves": [c.to_dict() for c in self.curves], "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> "BoundaryCurves":
        return cls(parameter=d["parameter"], mode=d["mode"], case=LoadCase.from_dict(d["case"]),
                   w_min=d["w_min"], w_max=d["w_max"], curves=[BoundaryCurve.from_dict(c) for c in d["curves"]],
                   cusps=[Cusp(**c) for c in d["cusps"]], grazing_value=_den(d["grazing_value"]),
                   grazing_w=_den(d["grazing_w"]), notes=list(d.get("notes", [])))

    def to_dataset(self):
        """xarray Dataset: the points of all curves along ``point`` (``curve`` index, kind and
        label per point) and the cusps along ``cusp``; the scalars as attributes."""

        rows = {"curve": [], "kind": [], "w": [], "value": [], "label": [], "p0": [], "v0": []}
        for i, c in enumerate(self.curves):
            n = len(c.w)
            rows["curve"] += [i] * n
            rows["kind"] += [c.kind] * n
            rows["w"] += list(map(float, c.w))
            rows["value"] += list(map(float, c.value))
            rows["label"] += list(c.label)
            rows["p0"] += list(map(float, c.p0)) if c.p0 is not None else [math.nan] * n
            rows["v0"] += list(map(float, c.v0)) if c.v0 is not None else [math.nan] * n
        ds = xr.Dataset(
            {"curve": ("point", np.array(rows["curve"], "int32")),
             "kind": ("point", np.array(rows["kind"], dtype=str)),
             "w": ("point", np.array(rows["w"]), {"long_name": "Mesh frequency w"}),
             "value": ("point", np.array(rows["value"]), {"long_name": f"Parameter {self.parameter}"}),
             "label": ("point", np.array(rows["label"], dtype=str)),
             "p0": ("point", np.array(rows["p0"])), "v0": ("point", np.array(rows["v0"])),
             "cusp_w": ("cusp", np.array([c.w for c in self.cusps], float)),
             "cusp_value": ("cusp", np.array([c.value for c in self.cusps], float)),
             "cusp_observable": ("cusp", np.array([c.observable for c in self.cusps], "int8")),
             "curve_stop_reason": ("curve_index", np.array([c.stop_reason for c in self.curves], dtype=str))})
        ds.attrs.update({"title": "hypoid exact boundary curves", "parameter": self.parameter,
                         "mode": self.mode, "w_min": float(self.w_min), "w_max": float(self.w_max),
                         "critical": float(self.critical), "critical_w": float(self.critical_w),
                         "grazing_value": float(self.grazing_value), "grazing_w": float(self.grazing_w),
                         "case_json": json.dumps(self.case.to_dict()), "notes": "; ".join(self.notes)})
        return ds

    def save(self, path) -> None:
        """Write ``.json`` (:meth:`to_dict`) or ``.nc`` (:meth:`to_dataset`)."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".json":
            path.write_text(json.dumps(self.to_dict()) + "\n")
        elif suffix == ".nc":
            self.to_dataset().to_netcdf(path)
        else:
            raise ValidationError("path", f"unknown file type {path.suffix!r}; use .json or .nc")

    @classmethod
    def load(cls, path) -> "BoundaryCurves":
        """Read a file written by :meth:`save`."""
        path = Path(path)
        if path.suffix.lower() == ".json":
            return cls.from_dict(json.loads(path.read_text()))
        if path.suffix.lower() == ".nc":

            with xr.open_dataset(path) as ds:
                ds = ds.load()
            curves = []
            for i in range(ds.sizes.get("curve_index", 0)):
                sel = ds["curve"].values == i
                kind = str(ds["kind"].values[sel][0]) if sel.any() else ""
                p0 = ds["p0"].values[sel]
                has = kind != "grazing"
                curves.append(BoundaryCurve(kind=kind, parameter=ds.attrs["parameter"], w=ds["w"].values[sel],
                                            value=ds["value"].values[sel], label=[str(x) for x in ds["label"].values[sel]],
                                            p0=p0 if has else None, v0=ds["v0"].values[sel] if has else None,
                                            stop_reason=str(ds["curve_stop_reason"].values[i])))
            cusps = [Cusp(w=float(a), value=float(b), p0=math.nan, v0=math.nan, observable=bool(c))
                     for a, b, c in zip(ds["cusp_w"].values, ds["cusp_value"].values, ds["cusp_observable"].values)]
            notes = [n for n in ds.attrs.get("notes", "").split("; ") if n]
            return cls(parameter=ds.attrs["parameter"], mode=ds.attrs["mode"],
                       case=LoadCase.from_dict(json.loads(ds.attrs["case_json"])), w_min=ds.attrs["w_min"],
                       w_max=ds.attrs["w_max"], curves=curves, cusps=cusps,
                       grazing_value=float(ds.attrs["grazing_value"]), grazing_w=float(ds.attrs["grazing_w"]),
                       notes=notes)
        raise ValidationError("path", f"unknown file type {path.suffix!r}; use .json or .nc")

    def summary(self) -> str:
        """A few lines: the critical value, the grazing value and each curve."""
        name = self.parameter
        lines = [f"exact boundary in {name} ({self.mode} mesh) over w = {self.w_min:g}..{self.w_max:g}"]
        if math.isfinite(self.critical):
            lines.append(f"  jumps end at {name}* = {self.critical:.6g} (cusp at w = {self.critical_w:.6g})")
        else:
            lines.append(f"  no cusp located: {name}* not determined in range")
        if math.isfinite(self.grazing_value):
            lines.append(f"  linear at every frequency above {name}_g = {self.grazing_value:.6g} "
                         f"(grazing at w = {self.grazing_w:.6g})")
        for c in self.curves:
            lines.append(f"  {c.kind:16s} {len(c.w):4d} points, w {np.min(c.w):.4f}..{np.max(c.w):.4f}, "
                         f"{name} {np.min(c.value):.4f}..{np.max(c.value):.4f} ({c.stop_reason})")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _den(x):
    return math.nan if x is None else float(x)


# ---------------------------------------------------------------------------------------------
# fold / PD curves
# ---------------------------------------------------------------------------------------------
def _scale_for(u):
    # unknowns of comparable size: states in half-backlash units, w ~ 1, lambda by its value
    return np.array([max(1.0, abs(u[0])), max(1.0, abs(u[1])), 0.1, max(0.1 * abs(u[3]), 0.05)])


def _orbit_labels(kind, J):
    mu = np.linalg.eigvals(J)
    if kind == "fold":
        other = mu[np.argmax(np.abs(mu - 1.0))]
    else:
        other = mu[np.argmax(np.abs(mu + 1.0))]
    other = float(np.real(other))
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
                         lam_range=None, max_points=200, ds=0.05, until_cusp=False):
    """Follow the fold (or period-doubling) curve through ``u0 = (p0, v0, w, lambda)`` both ways.

    Returns ``(curve, cusps, system)``: a :class:`BoundaryCurve` ordered along the curve and the
    located turning points in lambda (cusps, for folds).  ``until_cusp``: one way only, towards
    increasing lambda, ending just past the first turning point (what a critical value needs).
    """
    system = OrbitCurveSystem(path, kind, n_min)
    u0 = np.asarray(u0, float)
    scale = _scale_for(u0)
    cont = Arclength(system, scale, ds=ds, ds_max=0.25)
    r = system.evaluate(u0)
    if r is None:
        raise ShootingError("the start of the curve is not a finite orbit")
    tau0 = _tangent(r[1] * scale[None, :], None)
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
        lab, oth = _orbit_labels(kind, J)
        labels.append(lab)
        others.append(oth)
    cusps = []
    if kind == "fold":
        for i in range(len(zs) - 1):
            if taus[i][3] * taus[i + 1][3] < 0.0 and taus[i][3] != 0.0:
                # a turning point of the fold curve in lambda: the cusp
                ds_i = float(np.dot(taus[i], zs[i + 1] - zs[i]))
                best = cont.locate(zs[i], taus[i], ds_i, lambda z, t: t[3], s_tol=1e-4 * ds_i)
                if best is None:
                    continue
                uc = best[0] * scale
                # the cusp ends a jump if the folds on either side are observable ones
                obs = labels[i] == "jump" or labels[i + 1] == "jump"
                cusps.append(Cusp(w=float(uc[2]), value=float(uc[3]), p0=float(uc[0]), v0=float(uc[1]),
                                  observable=bool(obs)))
    U = np.array(us)
    curve = BoundaryCurve(kind=kind, parameter=path.parameter, w=U[:, 2], value=U[:, 3], label=labels,
                          p0=U[:, 0], v0=U[:, 1], other_multiplier=np.array(others),
                          stop_reason=f"one end: {rb}; other end: {ra}")
    return curve, cusps, system


def _on_curve(curve: BoundaryCurve, w: float, lam: float, x) -> bool:
    """True if ``curve`` passes through the orbit ``x`` at (w, lam) (up to local spacing)."""
    P = np.column_stack([curve.p0, curve.v0, curve.w, curve.value])
    q = np.array([x[0], x[1], w, lam])
    sc = np.array([1.0, 1.0, 0.05, 0.05 * max(abs(lam), 0.1)])
    d = np.linalg.norm((P - q) / sc, axis=1)
    return bool(d.min() < 0.5)


# ---------------------------------------------------------------------------------------------
# grazing
# ---------------------------------------------------------------------------------------------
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


def grazing_curve(path: ParameterPath, w_min: float, w_max: float, *, n_min=256, max_points=400):
    """The grazing curve ``p_min(w, lambda) = 1`` over ``[w_min, w_max]`` by pseudo-arclength.

    Starts at the first frequency where the parameter range brackets the root; a piece that
    leaves the range stops there and the next piece starts where it re-enters.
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
        w = grid[i]
        lam = root_at(w)
        if lam is None:
            i += 1
            continue
        u0 = np.array([w, lam])
        scale = np.array([0.1, max(0.1 * abs(lam), 0.05)])
        cont = Arclength(gs, scale, ds=0.05, ds_max=0.3, min_cos=0.98)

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


# ---------------------------------------------------------------------------------------------
# seeds: folds and period doublings of the case's own branches
# ---------------------------------------------------------------------------------------------
def seed_bifurcations(case: LoadCase, w_min: float, w_max: float, settings=None, branches=None):
    """Located folds and period doublings (period-1 orbits) of the case's branches:
    ``[(kind, u = (p0, v0, w, lambda-independent))]`` from :func:`compute_branches`."""

    bs = branches if branches is not None else compute_branches(case, w_min, w_max, settings=settings)
    out = []
    for b in bs.bifurcations:
        if b.type in ("fold", "period_doubling") and b.orbit.n_periods == 1:
            out.append((b.type, b.orbit))
    return out, bs


# ---------------------------------------------------------------------------------------------
# the entry points
# ---------------------------------------------------------------------------------------------
def boundary_curves(case: LoadCase, w_min: float = 0.1, w_max: float = 2.5, parameter: str = "tp", *,
                    fixed_mesh: bool | None = None, table=None, extrapolate: bool = False, settings=None,
                    value_range=None, max_points: int = 200, grazing: bool = True,
                    period_doubling: bool = True, branches=None) -> BoundaryCurves:
    """Grazing, fold and period-doubling curves of ``case`` in (w, ``parameter``), with cusps.

    The folds and period doublings of the case's own periodic-orbit branches over
    ``[w_min, w_max]`` (:func:`hypoid.analysis.continuation.compute_branches`, or ``branches``) are
    each continued in ``parameter`` both ways until the curve leaves the frequency interval,
    the parameter's range (the table's load range for ``tp`` with the load-dependent mesh,
    unless ``extrapolate``) or ``value_range``, or closes.  A fold curve that passes a
    turning point in the parameter has a cusp there: the hysteresis loop of its two folds ends.
    The grazing curve of the contact orbit and its envelope complete the picture.
    """
    w_min, w_max = _check_interval(w_min, w_max)
    path = ParameterPath(case, parameter, fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
    if not path.inside(path.value0):
        raise ValidationError(parameter, f"{path.value0} is outside the range {path.bounds}")
    n_min = _n_min(settings)
    if value_range is not None:
        value_range = (float(value_range[0]), float(value_range[1]))
    out = BoundaryCurves(parameter=parameter, mode=path.mode, case=case, w_min=w_min, w_max=w_max)
    seeds, _ = seed_bifurcations(case, w_min, w_max, settings, branches)
    for kind, orbit in seeds:
        if kind == "period_doubling" and not period_doubling:
            continue
        if any(c.kind == kind and _on_curve(c, orbit.w, path.value0, orbit.x) for c in out.curves):
            continue  # already on a continued curve (e.g. the other fold of the same loop)
        u0 = np.array([orbit.x[0], orbit.x[1], orbit.w, path.value0])
        try:
            curve, cusps, _ = continue_orbit_curve(path, kind, u0, n_min=n_min, w_min=w_min, w_max=w_max,
                                                   lam_range=value_range, max_points=max_points)
        except ShootingError as err:
            out.notes.append(f"{kind} at w = {orbit.w:.5g}: not continued ({err})")
            continue
        out.curves.append(curve)
        out.cusps += cusps
        for why in curve.stop_reason.split("; "):
            if "left_table_range" in why:
                out.notes.append(f"a {kind} curve leaves the table's load range {path.bounds} and stops there "
                                 "(pass extrapolate=True to follow it further)")
    if grazing:
        g_curves, gs = grazing_curve(path, w_min, w_max, n_min=n_min)
        out.curves = g_curves + out.curves
        lam, w, reason = grazing_value(path, w_min, w_max, n_min=n_min)
        out.grazing_value, out.grazing_w = lam, w
        if reason:
            out.notes.append(f"grazing value not bracketed by the range {path.bounds}: {reason}")
    return out


@dataclass
class CriticalLoad:
    """Tp* (jumps end, at the cusp frequency ``w_cusp``) and the grazing load Tp_g (linear at
    every frequency above it, touching at ``w_grazing``) at one damping ratio.  For
    :func:`critical_damping` the same with zeta in place of Tp (``value_star`` / ``value_grazing``).
    """

    zeta: float
    tp: float
    parameter: str
    value_star: float
    w_cusp: float
    value_grazing: float
    w_grazing: float
    mode: str
    reason: str = ""

    @property
    def tp_star(self) -> float:
        return self.value_star if self.parameter == "tp" else math.nan

    @property
    def tp_grazing(self) -> float:
        return self.value_grazing if self.parameter == "tp" else math.nan

    def to_dict(self) -> dict:
        if self.parameter == "tp":
            return {"zeta": _num(self.zeta), "tp_star": _num(self.value_star), "w_cusp": _num(self.w_cusp),
                    "tp_grazing": _num(self.value_grazing), "w_grazing": _num(self.w_grazing),
                    "mode": self.mode, "reason": self.reason}
        return {"tp": _num(self.tp), "zeta_star": _num(self.value_star), "w_cusp": _num(self.w_cusp),
                "zeta_grazing": _num(self.value_grazing), "w_grazing": _num(self.w_grazing),
                "mode": self.mode, "reason": self.reason}


def _check_interval(w_min, w_max):
    try:
        w_min, w_max = float(w_min), float(w_max)
    except (TypeError, ValueError):
        raise ValidationError("w_min", "expected numbers") from None
    if not (math.isfinite(w_min) and w_min > 0):
        raise ValidationError("w_min", f"must be finite and > 0, got {w_min}")
    if not (math.isfinite(w_max) and w_max > w_min):
        raise ValidationError("w_max", f"must be finite and > w_min = {w_min}, got {w_max}")
    return w_min, w_max


def _n_min(settings):

    return _steps(resolve_settings(settings))


def _hysteresis_window(case, w_min, w_max, settings):
    """Frequency windows around the case's hysteresis loops (up and down sweeps differ)."""

    res = sweep(case, frequency_grid(w_min, w_max, 0.01), direction="both", settings=settings, parallel=False)
    return [(max(w_min, a - 0.03), min(w_max, b + 0.03)) for a, b in hysteresis_intervals(res)]


def _cusps_of(path, kind_case, w_min, w_max, settings, n_min, lam_range=None):
    """Cusps of the fold curves through the folds of ``kind_case``'s hysteresis loops, the
    curves, and those that left the parameter range before their cusp (the jumps of that loop
    end beyond the range)."""

    cusps = []
    curves = []
    escaped = []
    for a, b in _hysteresis_window(kind_case, w_min, w_max, settings):
        bs = compute_branches(kind_case, a, b, settings=settings, max_period=1)
        # both folds of a loop lie on one fold curve through its cusp: follow the upper one and
        # fall back on the next only if that curve ends without a cusp
        for bif in sorted(bs.bifurcations, key=lambda x: -x.w):
            if bif.type != "fold":
                continue
            if any(_on_curve(c, bif.w, path.value0, bif.orbit.x) for c in curves):
                continue
            u0 = np.array([bif.orbit.x[0], bif.orbit.x[1], bif.w, path.value0])
            try:
                curve, cs, _ = continue_orbit_curve(path, "fold", u0, n_min=n_min, w_min=w_min, w_max=w_max,
                                                    lam_range=lam_range, max_points=150, until_cusp=True)
            except ShootingError:
                continue
            curves.append(curve)
            found = [c for c in cs if c.observable]
            cusps += found
            if found:
                break  # this window's loop is done; the next window may hold another loop
            if "left_table_range" in curve.stop_reason or "parameter_bound" in curve.stop_reason:
                # this loop's folds reach the end of the range still apart: its cusp lies beyond
                escaped.append(curve)
                break
    return cusps, curves, escaped


class _CuspTracker:
    """Continue one cusp in a second parameter mu (zeta for Tp*, Tp for zeta*).

    At the new mu the fold curve is found on the plane through the predicted cusp normal to the
    previous cusp's tangent (the fold curve crosses it transversally near its new cusp), then the
    turning point in lambda is located along the curve by a secant on the tangent's lambda part.
    """

    def __init__(self, make_path, n_min):
        self.make_path = make_path
        self.n_min = n_min
        self.history = []  # (mu, u, tau_scaled, scale)

    def start(self, mu, cusp: Cusp):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, "fold", self.n_min)
        u = np.array([cusp.p0, cusp.v0, cusp.w, cusp.value])
        scale = _scale_for(u)
        r = system.evaluate(u)
        tau = _tangent(r[1] * scale[None, :], None)
        self.history = [(mu, u, tau, scale)]
        return system

    def step(self, mu):
        path = self.make_path(mu)
        system = OrbitCurveSystem(path, "fold", self.n_min)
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
        tau = _tangent(A, tau0)
        # the cusp is the zero of the tangent's lambda part, which is linear in the arclength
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
            t1 = _tangent(rr[1], d)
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
        obs = _orbit_labels("fold", system.monodromy(uc))[0]
        return Cusp(w=float(uc[2]), value=float(uc[3]), p0=float(uc[0]), v0=float(uc[1]),
                    observable=True), obs, system.evaluations


def critical_loads(zetas, *, case: LoadCase | None = None, tp_seed: float = 2.01, fixed_mesh: bool = False,
                   table=None, extrapolate: bool = False, w_min: float = 0.1, w_max: float = 2.5,
                   settings=None, grazing: bool = True) -> list:
    """Tp*(zeta) and Tp_g(zeta) over the damping ratios ``zetas``.

    The cusp is located once (folds of the hysteresis loops at the case's load and damping --
    default Tp ``tp_seed`` at the listed zeta closest to 0.04, where Table 2's 2.01 has a single
    loop -- continued in Tp to their cusp) and then continued in zeta in steps of at most 0.004
    (:class:`_CuspTracker`), so each further zeta costs a few Newton solves, not a sweep.  With
    ``fixed_mesh`` the mesh of ``case`` (default: the table's at ``tp_seed``) stays fixed while
    Tp varies; otherwise the table's load-dependent mesh is used.
    """
    zetas = np.asarray(zetas, float).ravel()
    if zetas.size == 0 or not np.all(np.isfinite(zetas)) or np.any(zetas <= 0) or np.any(zetas > 1):
        raise ValidationError("zeta", "expected damping ratios in (0, 1]")
    w_min, w_max = _check_interval(w_min, w_max)
    settings = resolve_settings(settings)
    n_min = _n_min(settings)
    if case is None:
        # seed where Table 2's Tp 2.01 has a single hysteresis loop (zeta 0.04): at light damping
        # several loops coexist and the one whose cusp ends the jumps may leave the table
        case = LoadCase.from_table(tp_seed, zeta=float(zetas[np.argmin(np.abs(zetas - 0.04))]), table=table,
                                   extrapolate=extrapolate)
    elif not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")

    def make_path(z):
        return ParameterPath(case.copy(zeta=float(z)), "tp", fixed_mesh=fixed_mesh, table=table,
                             extrapolate=extrapolate)

    # seed at the case's own zeta (whether or not it is in the list), then track outwards
    z0 = float(case.zeta)
    results = {}
    # -- the cusp at z0 ---------------------------------------------------------------------
    path0 = make_path(z0)
    cusps, _, escaped = _cusps_of(path0, path0.case, w_min, w_max, settings, n_min)
    if escaped:
        for z in zetas:
            results[float(z)] = (math.nan, math.nan, f"left_table_range: at zeta = {z0:g} a hysteresis loop "
                                                     "persists beyond the table's load range (seed at a larger "
                                                     "zeta to continue the cusp)")
    elif cusps:
        top = max(cusps, key=lambda c: c.value)
        tracker = _CuspTracker(make_path, n_min)
        tracker.start(z0, top)
        if np.any(np.isclose(zetas, z0, rtol=0, atol=1e-14)):
            results[z0] = (top.value, top.w, "")
        # continue the cusp up and down in zeta from z0 through the requested values
        for side in (np.sort(zetas[zetas > z0]), np.sort(zetas[zetas < z0])[::-1]):
            tracker.history = tracker.history[:1]
            for k, z in enumerate(side):
                res = _track_to(tracker, float(z))
                if res is None or isinstance(res, str):
                    why = ("left_table_range: the cusp leaves the table's load range" if res == "left_range"
                           else "cusp continuation failed")
                    for zz in side[k:]:
                        results[float(zz)] = (math.nan, math.nan, why)
                    break
                results[float(z)] = (res.value, res.w, "")
    else:
        for z in zetas:
            results[float(z)] = (math.nan, math.nan, f"no hysteresis at Tp = {case.tp:g}, zeta = {z0:g} to start from")
    grazes = {}
    if grazing:
        # the same outward order as the cusp: each Newton solve starts from its neighbour's
        start_env = None
        for side in (np.array([z0]), np.sort(zetas[zetas > z0]), np.sort(zetas[zetas < z0])[::-1]):
            env = None
            for z in side:
                path = make_path(z)
                gs = GrazingSystem(path, n_min)
                if env is None:
                    env = GrazingEnvelope(gs, w_min, w_max)
                    if start_env is not None and start_env.candidates:
                        env.candidates = list(start_env.candidates)
                else:
                    env.gs = gs
                grazes[float(z)] = grazing_value(path, w_min, w_max, n_min=n_min, envelope=env)
                if start_env is None:
                    start_env = env
    out = []
    for z in zetas:
        star, wc, why = results.get(float(z), results.get(z0, (math.nan, math.nan, "")))
        lam_g, w_g, reason = grazes.get(float(z), (math.nan, math.nan, ""))
        msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "") if x)
        out.append(CriticalLoad(zeta=float(z), tp=math.nan, parameter="tp", value_star=star, w_cusp=wc,
                                value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table",
                                reason=msg))
    return out


def _track_to(tracker: _CuspTracker, mu: float, min_step: float = 1e-4, max_step: float = 0.004):
    """Advance the tracker to ``mu`` in steps of at most ``max_step`` (so the secant predictor
    stays on the same cusp curve), halving the step while the corrector fails."""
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
        res = r[0]
    return res


def critical_load(zeta: float = 0.04, **options) -> CriticalLoad:
    """Tp* (the exact end of the jumps: the cusp of the fold curves) with its cusp frequency,
    and the grazing load Tp_g, at one damping ratio.  ``options`` as :func:`critical_loads`.

    >>> r = critical_load(zeta=0.04)      # doctest: +SKIP
    >>> r.tp_star, r.w_cusp, r.tp_grazing
    """
    return critical_loads([zeta], **options)[0]


def critical_damping(tp: float = 2.01, *, case: LoadCase | None = None, zeta_seed: float = 0.04,
                     fixed_mesh: bool = False, table=None, extrapolate: bool = False, w_min: float = 0.1,
                     w_max: float = 2.5, settings=None) -> CriticalLoad:
    """zeta* at load ``tp``: the damping above which this load stops jumping (the cusp of the
    fold curves in (w, zeta)), and zeta_g, above which its response is linear at every frequency.
    The folds are seeded at ``zeta_seed`` (or the case's zeta)."""
    settings = resolve_settings(settings)
    n_min = _n_min(settings)
    w_min, w_max = _check_interval(w_min, w_max)
    if case is None:
        case = LoadCase.from_table(tp, zeta=zeta_seed, table=table, extrapolate=extrapolate)
    if fixed_mesh:
        case = case.copy(tp=float(tp))
    path = ParameterPath(case, "zeta", fixed_mesh=True)
    cusps, _, escaped = _cusps_of(path, case, w_min, w_max, settings, n_min)
    if escaped:
        star, wc, why = math.nan, math.nan, "parameter_bound: a hysteresis loop persists to the largest zeta"
    elif cusps:
        top = max(cusps, key=lambda c: c.value)
        star, wc, why = top.value, top.w, ""
    else:
        star, wc, why = math.nan, math.nan, f"no hysteresis at zeta = {case.zeta:g} to start from"
    lam_g, w_g, reason = grazing_value(path, w_min, w_max, n_min=n_min)
    msg = "; ".join(x for x in (why, f"grazing {reason}" if reason else "") if x)
    return CriticalLoad(zeta=math.nan, tp=float(case.tp), parameter="zeta", value_star=star, w_cusp=wc,
                        value_grazing=lam_g, w_grazing=w_g, mode="fixed" if fixed_mesh else "table", reason=msg)


# ---------------------------------------------------------------------------------------------
# margins of one case, and the STD > Fs rule against the exact curves
# ---------------------------------------------------------------------------------------------
#: Tp*(zeta) and Tp_g(zeta) of the paper's Table 2 (load-dependent mesh, w = 0.1..2.5), computed
#: by ``hypoid boundary --zeta 0.01:0.15:71`` and shipped so the dashboard answers instantly.
SHIPPED_SERIES = "data/exact_boundary_table2.json"


def shipped_series() -> dict | None:
    """The shipped Table 2 series as arrays ``zeta``, ``tp_star``, ``w_cusp``, ``tp_grazing``,
    ``w_grazing`` (None if the file is missing)."""
    from importlib import resources

    try:
        doc = json.loads(resources.files("hypoid").joinpath(SHIPPED_SERIES).read_text())
    except (FileNotFoundError, OSError):
        return None
    rows = doc["critical_loads"]
    return {k: np.array([np.nan if r[k] is None else r[k] for r in rows], float)
            for k in ("zeta", "tp_star", "w_cusp", "tp_grazing", "w_grazing")}


def _interp_series(series: dict, zeta: float, key: str) -> float:
    z = series["zeta"]
    y = series[key]
    ok = np.isfinite(y)
    if not (z[0] - 1e-12 <= zeta <= z[-1] + 1e-12):
        return math.nan
    # inside a stretch of finite values only (NaN marks: out of the table's range there)
    i = int(np.searchsorted(z, zeta))
    lo, hi = max(i - 1, 0), min(i, z.size - 1)
    if not (ok[lo] and ok[hi]):
        return math.nan
    from scipy.interpolate import PchipInterpolator

    return float(PchipInterpolator(z[ok], y[ok])(zeta))


def exact_margins(case: LoadCase, *, compute: bool = False, w_min: float = 0.1, w_max: float = 2.5,
                  settings=None) -> dict | None:
    """Tp*, Tp_g at the case's zeta and where the case's load sits between them.

    For a case of the paper's Table 2 the shipped series is interpolated in zeta (PCHIP on a
    0.002 grid: well below 1e-4 in Tp); otherwise, with ``compute``, :func:`critical_load` runs
    (seconds).  Returns None when neither applies.  ``text`` is the verdict sentence.
    """

    series = shipped_series() if _mesh_matches_table(case, default_table()) else None
    star = wc = tg = wg = math.nan
    if series is not None and (w_min, w_max) == (0.1, 2.5):
        star, wc = _interp_series(series, case.zeta, "tp_star"), _interp_series(series, case.zeta, "w_cusp")
        tg, wg = _interp_series(series, case.zeta, "tp_grazing"), _interp_series(series, case.zeta, "w_grazing")
        source = "shipped Table 2 series"
    elif compute:
        fixed = not _mesh_matches_table(case, default_table())
        r = critical_load(case.zeta, case=case, tp_seed=case.tp, fixed_mesh=fixed, w_min=w_min, w_max=w_max,
                          settings=settings)
        star, wc, tg, wg = r.tp_star, r.w_cusp, r.tp_grazing, r.w_grazing
        source = "computed"
    else:
        return None
    return {"tp": float(case.tp), "zeta": float(case.zeta), "tp_star": star, "w_cusp": wc, "tp_grazing": tg,
            "w_grazing": wg, "source": source, "text": margin_text(case.tp, star, tg, wc, wg)}


def margin_text(tp: float, star: float, graze: float, w_cusp: float = math.nan, w_graze: float = math.nan,
                frequency=None) -> str:
    """"linear at every frequency above Tp_g = …; jumps end at Tp* = …; this load is …% below it"."""
    f = frequency or (lambda w: f"ω/ωn {w:.4f}")
    parts = []
    if math.isfinite(graze):
        parts.append(f"linear at every frequency above Tp_g = {graze:.4f} (grazing at {f(w_graze)})")
    else:
        parts.append("grazing load outside the table's load range")
    if math.isfinite(star):
        parts.append(f"jumps end at Tp* = {star:.4f} (cusp at {f(w_cusp)})")
        pct = 100.0 * (star - tp) / star
        if pct > 0:
            parts.append(f"this load is {pct:.1f} % below it: it jumps")
        elif math.isfinite(graze) and tp >= graze:
            parts.append(f"this load is {-pct:.1f} % above it and above Tp_g: linear response")
        else:
            parts.append(f"this load is {-pct:.1f} % above it: no jump, impacts possible below Tp_g")
    else:
        parts.append("Tp* outside the table's load range")
    return "; ".join(parts)


def compare_criterion(boundary, critical=None):
    """The STD > Fs rule against the exact curves over the cells of a boundary map.

    ``boundary``: a :func:`hypoid.analysis.boundary_map.boundary_map` dataset (table mesh, w = 0.1..2.5).
    ``critical``: ``{zeta: CriticalLoad}`` (default: :func:`critical_loads` at the map's zetas).
    Returns a pandas DataFrame, one row per cell: the sweep's jumps, max STD / Fs, the rule's
    verdict, the exact one (jumps iff Tp < Tp*; linear iff Tp >= Tp_g), the margins
    ``tp - tp_star`` and ``tp - tp_grazing``, and ``rule`` = ``agrees``, ``false jump`` (rule says
    jump, none exists) or ``missed jump`` (a jump exists, the rule says linear).
    """

    zetas = [float(z) for z in boundary["zeta"].values]
    if critical is None:
        critical = {r.zeta: r for r in critical_loads(zetas)}
    rows = []
    for i, tp in enumerate(boundary["tp"].values):
        for k, z in enumerate(zetas):
            r = critical[z] if z in critical else min(critical.values(), key=lambda c: abs(c.zeta - z))
            ratio = float(boundary["max_std_over_fs"].values[i, k])
            rule = ratio > 1.0
            # a NaN with "left_table_range" / "above_range": the curve lies above the table's loads
            exact = bool(tp < r.tp_star) if math.isfinite(r.tp_star) else (
                True if "left_table_range" in r.reason else None)
            linear = bool(tp >= r.tp_grazing) if math.isfinite(r.tp_grazing) else (
                False if "above_range" in r.reason else None)
            rows.append({"tp": float(tp), "zeta": z, "n_jumps": int(boundary["n_jumps"].values[i, k]),
                         "max_std_over_fs": ratio, "rule_jump": rule, "exact_jump": exact,
                         "exact_linear": linear,
                         "tp_star": r.tp_star, "tp_grazing": r.tp_grazing,
                         "margin_star": float(tp - r.tp_star), "margin_grazing": float(tp - r.tp_grazing),
                         "rule": ("n/a" if exact is None else "agrees" if rule == exact
                                  else "false jump" if rule else "missed jump")})
    return pd.DataFrame(rows)


__all__ = ["BoundaryCurve", "BoundaryCurves", "CriticalLoad", "Cusp", "ParameterPath", "boundary_curves",
           "compare_criterion", "exact_margins", "margin_text", "shipped_series",
           "continue_orbit_curve", "critical_damping", "critical_load", "critical_loads", "grazing_curve",
           "grazing_value"]
