"""Physical <-> dimensionless conversion (docs/model.md, "Dimensionless equation" and
"Physical units").

    m_em    = 1 / (lambda_pm^2 / Ip + lambda_gm^2 / Ig)          mean equivalent mass [kg]
    omega_n = sqrt(k_mm / m_em)                                   natural frequency [rad/s]
    eta     = lambda_gm^2 Ip / (lambda_pm^2 Ig)
    Tp~     = lambda_pm Tp / (b omega_n^2 Ip)
    Fs      = Tp / lambda_pm                                      mean mesh force [N]

Scales back: force F = k_mm b F~ [N] (so (1 + eta) Tp~ maps to Fs exactly), displacement
p = b p~ [m], time t = t~ / omega_n, mesh frequency omega = w omega_n [rad/s]; the pinion turns
at f_mesh / z_p rev/s (one mesh cycle per pinion tooth).
"""
from __future__ import annotations

import json
import math
import numbers
from pathlib import Path

import param

from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.model.files import read_document
from hypoid.model.params import Count, Finite

#: The fields of a system file (JSON object); zeta may be left out (0.04, the paper's default),
#: every physical quantity must be given: a default k_mm or b silently assumed would put the
#: wrong numbers on every axis.
SYSTEM_FIELDS = ("ip", "ig", "lambda_pm", "lambda_gm", "kmm", "backlash", "torque", "pinion_teeth", "zeta")
OPTIONAL_FIELDS = ("zeta",)


#: What :meth:`PhysicalSystem.table1` assumes beyond the paper's Table 1 (shown in reports).
TABLE1_ASSUMPTIONS = ("The paper gives Ip, Ig and the 10:43 teeth, but neither kmm nor b nor the directional "
                      "radii. Assumed: λpm = 0.0391 m (0.048 m pitch radius × cos 35.5°), λgm = 0.168175 m "
                      "(so that η = 0.740 as in Table 2), kmm = 2e8 N/m (the order of published hypoid mesh "
                      "stiffness), b = 50 µm (0.1 mm backlash).")


class PhysicalSystem(param.Parameterized):
    """A gear pair in SI units. Defaults: the paper's Table 1 rear-axle pair (see ``table1``)."""

    ip = Finite(0.002, bounds=(0.0, 1e6), inclusive_bounds=(False, True), label="Ip (kg·m²)",
                doc="Pinion mass moment of inertia [kg m^2]")
    ig = Finite(0.05, bounds=(0.0, 1e6), inclusive_bounds=(False, True), label="Ig (kg·m²)",
                doc="Gear mass moment of inertia [kg m^2]")
    lambda_pm = Finite(0.0391, bounds=(0.0, 100.0), inclusive_bounds=(False, True), label="λpm (m)",
                       doc="Mean directional rotation radius of the pinion [m]")
    lambda_gm = Finite(0.168175, bounds=(0.0, 100.0), inclusive_bounds=(False, True), label="λgm (m)",
                       doc="Mean directional rotation radius of the gear [m]")
    kmm = Finite(2.0e8, bounds=(0.0, 1e13), inclusive_bounds=(False, True), label="kmm (N/m)",
                 doc="Mean mesh stiffness [N/m]")
    backlash = Finite(50e-6, bounds=(0.0, 10.0), inclusive_bounds=(False, True), label="b (m)",
                      doc="Half backlash b [m] (the gap is 2b)")
    torque = Finite(1367.6, bounds=(0.0, 1e8), label="Tp (N·m)", doc="Pinion torque [N m]")
    pinion_teeth = Count(10, bounds=(1, 10000), label="zp", doc="Number of pinion teeth [-]")
    zeta = Finite(0.04, bounds=(0.0, 1.0), inclusive_bounds=(False, True), label="ζ",
                  doc="Mesh damping ratio [-]")

    @classmethod
    def table1(cls, **overrides) -> "PhysicalSystem":
        """The paper's Table 1 pair (Ip 0.002, Ig 0.05 kg m^2, 10:43 teeth).

        The paper gives neither k_mm nor b nor the directional radii. Assumed here:
        lambda_pm = 0.0391 m (0.048 m pitch radius x cos 35.5 deg, a typical spiral angle) and
        lambda_gm = 0.168175 m, chosen so that eta = 0.740 as in Table 2; k_mm = 2e8 N/m (the
        order of published hypoid mesh stiffness); b = 50 um (0.1 mm backlash); and the torque
        1367.6 N m, which gives Tp~ = 2.010, the paper's default load, with these assumptions.
        """
        return cls(**overrides)

    @property
    def m_em(self) -> float:
        return 1.0 / (self.lambda_pm**2 / self.ip + self.lambda_gm**2 / self.ig)

    @property
    def omega_n(self) -> float:
        return math.sqrt(self.kmm / self.m_em)

    @property
    def eta(self) -> float:
        return self.lambda_gm**2 * self.ip / (self.lambda_pm**2 * self.ig)

    @property
    def tp(self) -> float:
        return self.lambda_pm * self.torque / (self.backlash * self.omega_n**2 * self.ip)

    @property
    def fs_newton(self) -> float:
        return self.torque / self.lambda_pm

    @property
    def force_scale(self) -> float:
        """Newtons per unit of dimensionless force: k_mm b."""
        return self.kmm * self.backlash

    def mesh_hz(self, w: float) -> float:
        return w * self.omega_n / (2.0 * math.pi)

    def pinion_rpm(self, w: float) -> float:
        return 60.0 * self.mesh_hz(w) / self.pinion_teeth

    def w_from_rpm(self, rpm: float) -> float:
        return rpm * self.pinion_teeth / 60.0 * 2.0 * math.pi / self.omega_n

    def force_newton(self, fd: float) -> float:
        return fd * self.force_scale

    def displacement_um(self, p: float) -> float:
        return p * self.backlash * 1e6

    # -- files and copies ------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The system as a JSON-ready dict (the system-file format, SI units)."""
        return {k: (int(v) if k == "pinion_teeth" else float(v)) for k in SYSTEM_FIELDS
                for v in [getattr(self, k)]}

    @classmethod
    def from_dict(cls, d) -> "PhysicalSystem":
        """A system from a system-file dict; an unknown, missing or bad field is a
        :class:`~hypoid.model.errors.ValidationError` naming it."""
        if not isinstance(d, dict):
            raise ValidationError("system", f"expected an object of {', '.join(SYSTEM_FIELDS)}, got {type(d).__name__}")
        for k in d:
            if k not in SYSTEM_FIELDS:
                raise ValidationError(str(k), f"unknown field; expected one of {', '.join(SYSTEM_FIELDS)}")
        missing = [k for k in SYSTEM_FIELDS if k not in d and k not in OPTIONAL_FIELDS]
        if missing:
            raise ValidationError(missing[0], "missing (a system file gives every physical quantity, in SI units)")
        values = dict(d)
        if isinstance(values.get("pinion_teeth"), float) and values["pinion_teeth"].is_integer():
            values["pinion_teeth"] = int(values["pinion_teeth"])  # JSON writers may print 10 as 10.0
        return cls(**values)

    @classmethod
    def from_file(cls, path) -> "PhysicalSystem":
        """A system from a JSON file of :data:`SYSTEM_FIELDS` (see :meth:`to_dict`)."""

        return cls.from_dict(read_document(path, "system", "a system file", suffixes=(".json",),
                                           max_bytes=64 * 1024))

    def to_file(self, path) -> None:

        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def copy(self, **overrides) -> "PhysicalSystem":
        return PhysicalSystem(**{**self.to_dict(), **overrides})

    def at_tp(self, tp: float) -> "PhysicalSystem":
        """A copy whose torque gives the dimensionless load ``tp`` (Tp = tp b omega_n^2 Ip / lambda_pm)."""
        if isinstance(tp, bool) or not isinstance(tp, numbers.Real) or not math.isfinite(tp) or tp < 0:
            raise ValidationError("tp", f"expected a finite load >= 0, got {tp!r}")
        return self.copy(torque=float(tp) * self.backlash * self.omega_n**2 * self.ip / self.lambda_pm)

    def load_case(self, table=None, extrapolate: bool = False):
        """The dimensionless :class:`~hypoid.model.case.LoadCase` of this system: the mesh harmonics
        of ``table`` (default the paper's Table 2) at this system's Tp, with this system's eta
        and zeta (the table's eta is replaced: eta is a property of the pair, and Fs in newtons
        equals (1 + eta) Tp k_mm b only with the pair's own eta)."""

        case = LoadCase.from_table(self.tp, zeta=self.zeta, table=table, extrapolate=extrapolate)
        return case.copy(eta=self.eta)

    def summary(self) -> dict:
        return {
            "eta": self.eta, "tp": self.tp, "zeta": self.zeta, "omega_n": self.omega_n,
            "m_em": self.m_em, "fs_newton": self.fs_newton, "fs": (1 + self.eta) * self.tp,
            "force_scale_newton": self.force_scale, "backlash_um": self.backlash * 1e6,
            "mesh_hz_at_w1": self.mesh_hz(1.0), "rpm_at_w1": self.pinion_rpm(1.0),
        }
