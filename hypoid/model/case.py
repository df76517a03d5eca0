"""The load case: a mesh, the load Tp, the damping ratio zeta, the damping model.

All quantities are dimensionless as in docs/model.md: displacement in half-backlash units b, time
in 1/omega_n, frequency in omega_n, stiffness in k_mm, radii in their means.
"""
from __future__ import annotations

import numpy as np
import param

from hypoid.model import layout as eq
from hypoid.model.errors import ValidationError
from hypoid.model.mesh import HarmonicSeries, MeshParameters
from hypoid.model.params import Finite
from hypoid.model.tables import default_table


class LoadCase(param.Parameterized):
    """One operating case: load, damping and the mesh it runs on.

    ``LoadCase.from_table(2.01)`` gives the paper's preset; ``to_array()`` packs the case into
    the flat array the kernels take (layout in :mod:`hypoid.numerics.equation`).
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
        """Flat float64 array in the kernels' order (:data:`hypoid.model.layout.PARAM_LAYOUT`)."""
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
