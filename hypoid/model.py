"""Model objects: the mesh (its four time-varying quantities) and the load case.

All quantities are dimensionless as in Wang & Lim (2011), eq. (8): displacement in half-backlash
units b, time in 1/omega_n, frequency in omega_n, stiffness in k_mm, radii in their means.
"""
from __future__ import annotations

import math
import numbers

import numpy as np
import param

from . import equation as eq
from .errors import ValidationError
from .params import Finite

#: Per quantity: (label, allowed amplitude range, note).  Radii and stiffness must stay positive,
#: so their amplitudes are bounded and their sum must be < 1.
QUANTITY_INFO = {
    "lambda_p": ("pinion directional rotation radius λp / λpm", (0.0, 0.5), "[–]"),
    "lambda_g": ("gear directional rotation radius λg / λgm", (0.0, 0.5), "[–]"),
    "k": ("mesh stiffness k / kmm", (0.0, 0.95), "[–]"),
    "e": ("unloaded transmission error e / b", (0.0, 50.0), "[half backlash b]"),
}
MAX_HARMONICS = 32
PHASE_LIMIT = 100.0  # radians; any phase is allowed, absurd ones are typos


class FloatList(param.List):
    """A list of finite floats, each within ``item_bounds``."""

    __slots__ = ["item_bounds"]

    def __init__(self, default=None, *, item_bounds=(None, None), **kwargs):
        self.item_bounds = item_bounds
        super().__init__(default=default if default is not None else [], **kwargs)

    def _validate(self, val):
        name = self.name or "value"
        if not isinstance(val, (list, tuple, np.ndarray)):
            raise ValidationError(name, f"expected a list of numbers, got {val!r}")
        if len(val) > MAX_HARMONICS:
            raise ValidationError(name, f"at most {MAX_HARMONICS} harmonics are supported, got {len(val)}")
        lo, hi = self.item_bounds
        for i, x in enumerate(val):
            if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(float(x)):
                raise ValidationError(f"{name}[{i}]", f"must be a finite number, got {x!r}")
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                raise ValidationError(f"{name}[{i}]", f"{x!r} is outside the allowed range [{lo}, {hi}]")


class HarmonicSeries(param.Parameterized):
    """A periodic mesh quantity: ``mean + sum_n a_n cos(n w t + phi_n)``.

    ``mean`` is 1 for the radii and the stiffness (they are scaled by their means) and 0 for the
    transmission error.  ``n`` runs from 1; Table 2 of the paper is the one-harmonic case.
    """

    quantity = param.Selector(default="k", objects=list(QUANTITY_INFO), constant=True,
                              doc="Which mesh quantity this series describes.")
    amplitudes = FloatList(default=[0.0], doc="Harmonic amplitudes a_n, n = 1, 2, … [same unit as the quantity]")
    phases = FloatList(default=[0.0], item_bounds=(-PHASE_LIMIT, PHASE_LIMIT),
                       doc="Harmonic phases phi_n [rad]")

    def __init__(self, quantity="k", amplitudes=(0.0,), phases=None, **params):
        amplitudes = [float(a) if isinstance(a, numbers.Real) and not isinstance(a, bool) else a for a in amplitudes]
        if phases is None:
            phases = [0.0] * len(amplitudes)
        phases = [float(a) if isinstance(a, numbers.Real) and not isinstance(a, bool) else a for a in phases]
        if quantity not in QUANTITY_INFO:
            raise ValidationError("quantity", f"unknown mesh quantity {quantity!r}; expected one of {list(QUANTITY_INFO)}")
        super().__init__(quantity=quantity, name=quantity, **params)
        self._bounds = QUANTITY_INFO[quantity][1]
        # an instance-level copy of the parameter carries this quantity's amplitude range
        self.param.amplitudes.item_bounds = self._bounds
        self.set(amplitudes=amplitudes, phases=phases)

    def set(self, amplitudes=None, phases=None):
        """Set amplitudes and phases together (validated as a pair)."""
        amps = list(self.amplitudes if amplitudes is None else amplitudes)
        phs = list(self.phases if phases is None else phases)
        field = self.quantity
        try:
            self.param.amplitudes._validate(amps)
            self.param.phases._validate(phs)
        except ValidationError as err:
            raise ValidationError(f"{field}.{err.field}", str(err).split(": ", 1)[1]) from None
        self.check(amps, phs)
        with param.parameterized.discard_events(self):
            self.param.update(amplitudes=amps, phases=phs)
        self.param.trigger("amplitudes", "phases")

    def check(self, amps=None, phs=None):
        """Cross-field checks: one phase per amplitude; radii and stiffness stay positive."""
        amps = self.amplitudes if amps is None else amps
        phs = self.phases if phs is None else phs
        field = self.quantity
        if len(amps) != len(phs):
            raise ValidationError(f"{field}.phases", f"expected {len(amps)} phases (one per amplitude), got {len(phs)}")
        if field != "e" and sum(amps) >= 1.0:
            raise ValidationError(f"{field}.amplitudes",
                                  f"amplitudes sum to {sum(amps):.4g}; must stay below 1 so {field} stays positive")

    @property
    def nharm(self) -> int:
        return len(self.amplitudes)

    @property
    def mean(self) -> float:
        return 0.0 if self.quantity == "e" else 1.0

    def __call__(self, t, w):
        """Evaluate the series at times ``t`` for mesh frequency ``w`` (numpy, for plots)."""
        t = np.asarray(t, dtype=float)
        out = np.full_like(t, self.mean)
        for n, (a, ph) in enumerate(zip(self.amplitudes, self.phases), start=1):
            out += a * np.cos(n * w * t + ph)
        return out

    def to_dict(self) -> dict:
        return {"amplitudes": list(map(float, self.amplitudes)), "phases": list(map(float, self.phases))}

    def __repr__(self):
        return f"HarmonicSeries({self.quantity!r}, amplitudes={self.amplitudes}, phases={self.phases})"


class MeshParameters(param.Parameterized):
    """The time-varying mesh: ratio eta and the four harmonic series of Wang & Lim's eq. (9)."""

    eta = Finite(0.74, bounds=(0.0, 100.0), inclusive_bounds=(False, True), label="η",
                 doc="Inertia-radius ratio η = λgm² Ip / (λpm² Ig) [–]")
    lambda_p = param.ClassSelector(class_=HarmonicSeries, doc="Pinion directional rotation radius λp(t) [–]")
    lambda_g = param.ClassSelector(class_=HarmonicSeries, doc="Gear directional rotation radius λg(t) [–]")
    k = param.ClassSelector(class_=HarmonicSeries, doc="Mesh stiffness k(t) [–]")
    e = param.ClassSelector(class_=HarmonicSeries, doc="Unloaded transmission error e(t) [half backlash b]")

    def __init__(self, **params):
        for q in eq.QUANTITIES:
            v = params.get(q)
            if v is None:
                params[q] = HarmonicSeries(q, [0.0])
            elif isinstance(v, dict):
                params[q] = HarmonicSeries(q, v.get("amplitudes", [0.0]), v.get("phases"))
            elif not isinstance(v, HarmonicSeries):
                raise ValidationError(q, f"expected a HarmonicSeries or a dict, got {type(v).__name__}")
        super().__init__(**params)

    @property
    def series(self) -> dict[str, HarmonicSeries]:
        return {q: getattr(self, q) for q in eq.QUANTITIES}

    @property
    def nharm(self) -> int:
        return max(s.nharm for s in self.series.values())

    def to_dict(self) -> dict:
        return {"eta": float(self.eta), **{q: s.to_dict() for q, s in self.series.items()}}


class LoadCase(param.Parameterized):
    """One operating case: load, damping and the mesh it runs on.

    ``LoadCase.from_table(2.01)`` gives the paper's preset; ``to_array()`` packs the case into
    the flat array the kernels take (layout in :mod:`hypoid.equation`).
    """

    tp = Finite(2.01, bounds=(0.0, 1000.0), label="Tp",
                doc="Dimensionless pinion torque Tp~ = λpm Tp / (b ωn² Ip) [–]")
    zeta = Finite(0.04, bounds=(0.0, 1.0), inclusive_bounds=(False, True), label="ζ",
                  doc="Mesh damping ratio ζ (proportional damping, on only in contact) [–]")
    coast_ratio = Finite(1.0, bounds=(0.0, 10.0), inclusive_bounds=(False, True), label="coast/drive stiffness",
                         doc="Back-side (coast) to drive-side mesh stiffness ratio; 1 in the paper [–]")
    damping = param.Selector(default="contact", objects=list(eq.DAMPING_MODELS),
                             doc="contact: the paper's proportional damping, on only while the teeth "
                                 "touch; viscous: 2ζp' always (spur/helical form of Kahraman & Singh)")
    mesh = param.ClassSelector(class_=MeshParameters, doc="Time-varying mesh parameters")

    def __init__(self, **params):
        if "damping" in params and params["damping"] not in eq.DAMPING_MODELS:
            raise ValidationError("damping", f"unknown damping model {params['damping']!r}; "
                                             f"expected one of {list(eq.DAMPING_MODELS)}")
        if params.get("mesh") is None:
            params["mesh"] = MeshParameters()
        elif isinstance(params["mesh"], dict):
            params["mesh"] = MeshParameters(**params["mesh"])
        super().__init__(**params)

    @classmethod
    def from_table(cls, tp: float, zeta: float = 0.04, *, extrapolate: bool = False, table=None, **params) -> "LoadCase":
        """The case at load ``tp`` from a mesh table (default: the paper's Table 2).

        Between table rows the mesh parameters are interpolated (PCHIP, phases unwrapped);
        outside the table's range it is an error unless ``extrapolate=True``.
        """
        from .tables import default_table

        table = default_table() if table is None else table
        mesh = table.mesh_at(tp, extrapolate=extrapolate)
        return cls(tp=tp, zeta=zeta, mesh=mesh, **params)

    @classmethod
    def spur_kahraman_singh(cls, mean_force: float = 0.1, zeta: float = 0.05) -> "LoadCase":
        """Spur-gear preset after Kahraman & Singh (1991), viscous damping, constant radii:

            x'' + 2 zeta x' + k(t) f(x) = F_m + sum_n F_n (n w)^2 cos(n w t)
            k(t) = 1 - 0.2 cos wt - 0.1 cos 2wt - 0.05 cos 3wt,  F_n = 0.01, 0.004, 0.002

        Mapped onto this model with L = 1 (no radius variation), eta = 1, Tp = F_m / 2 and the
        forcing as a transmission error with amplitudes F_n (since -e'' = sum F_n (nw)^2 cos).
        """
        pi = float(np.pi)
        mesh = MeshParameters(
            eta=1.0,
            lambda_p=HarmonicSeries("lambda_p", [0.0]), lambda_g=HarmonicSeries("lambda_g", [0.0]),
            k=HarmonicSeries("k", [0.2, 0.1, 0.05], [pi, pi, pi]),
            e=HarmonicSeries("e", [0.01, 0.004, 0.002], [0.0, 0.0, 0.0]),
        )
        return cls(tp=mean_force / 2.0, zeta=zeta, damping="viscous", mesh=mesh)

    @property
    def fs(self) -> float:
        """Mean (static) mesh force Fs = (1 + η) Tp."""
        return (1.0 + self.mesh.eta) * self.tp

    def to_array(self) -> np.ndarray:
        """Flat float64 array in the kernels' order (:data:`hypoid.equation.PARAM_LAYOUT`)."""
        for s in self.mesh.series.values():
            s.check()
        nh = self.mesh.nharm
        prm = np.zeros(eq.HEADER + 8 * nh)
        prm[eq.ZETA] = self.zeta
        prm[eq.TP] = self.tp
        prm[eq.ETA] = self.mesh.eta
        prm[eq.COAST_RATIO] = self.coast_ratio
        prm[eq.DAMPING_MODEL] = eq.DAMPING_MODELS[self.damping]
        prm[eq.NHARM] = nh
        for qi, q in enumerate(eq.QUANTITIES):
            s = getattr(self.mesh, q)
            for n, (a, ph) in enumerate(zip(s.amplitudes, s.phases), start=1):
                i = eq.harmonic_offset(qi, n, nh)
                prm[i] = a
                prm[i + 1] = ph
        return prm

    def to_dict(self) -> dict:
        return {"tp": float(self.tp), "zeta": float(self.zeta), "coast_ratio": float(self.coast_ratio),
                "damping": self.damping, "mesh": self.mesh.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "LoadCase":
        d = dict(d)
        return cls(mesh=MeshParameters(**d.pop("mesh")), **d)

    def copy(self, **overrides) -> "LoadCase":
        """A new case with fields replaced (``tp``, ``zeta``, ``coast_ratio``, ``eta`` or a
        series as ``k=(amplitudes, phases)``)."""
        d = self.to_dict()
        for key, val in overrides.items():
            if key in ("tp", "zeta", "coast_ratio", "damping"):
                d[key] = val
            elif key == "eta":
                d["mesh"]["eta"] = val
            elif key in eq.QUANTITIES:
                amps, phs = val
                d["mesh"][key] = {"amplitudes": list(amps), "phases": list(phs)}
            else:
                raise ValidationError(key, "unknown case field")
        return LoadCase.from_dict(d)

    def __repr__(self):
        return f"LoadCase(tp={self.tp}, zeta={self.zeta}, mesh={self.mesh.to_dict()})"
