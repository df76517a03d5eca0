"""Display units: the one place that says how each quantity is labelled and scaled.

The engine computes in the model's dimensionless quantities (docs/model.md,
"Dimensionless equation"; "Physical units" for the factors).  A
:class:`DisplayUnits` turns them into what a plot, a table or a file shows: either those same
dimensionless quantities (:data:`DIMENSIONLESS`, the default) or SI-based engineering units of a
:class:`~hypoid.model.units.PhysicalSystem`::

    mesh frequency [Hz]   = w omega_n / 2 pi         pinion speed [rpm] = 60 Hz / z_p
    force [N]             = Fd k_mm b                 DTE [um]           = p b 1e6
    pinion torque [N m]   = Tp b omega_n^2 I_p / lambda_pm
    velocity [m/s]        = p' b omega_n              time [ms]          = t 1e3 / omega_n

The dashboard, the reports, the CLI and the result objects all take their labels and factors
from here, so a label and its scale cannot disagree.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from hypoid.model.errors import ValidationError
from hypoid.model.units import PhysicalSystem

UNIT_KINDS = ("dimensionless", "physical")


@dataclass(frozen=True)
class Axis:
    """One displayed quantity: ``display = scale * model value``.

    ``title`` is the axis label (``"Fd STD (N)"``); ``suffix`` is the unit as it goes into a
    column or variable name (``fd_std_N``); ``fmt`` is a Bokeh hover number format."""

    quantity: str
    unit: str
    scale: float = 1.0
    suffix: str = ""
    note: str = ""
    fmt: str = "0.0000"

    @property
    def title(self) -> str:
        return f"{self.quantity} ({self.unit}{', ' + self.note if self.note else ''})"

    @property
    def short(self) -> str:
        """The title without the note (hover labels, table headers)."""
        return f"{self.quantity} ({self.unit})"

    def to_display(self, x):
        """Model value(s) to displayed value(s) (numpy arrays, lists and scalars)."""
        return np.asarray(x, dtype=float) * self.scale if not np.isscalar(x) else float(x) * self.scale

    def text(self, x) -> str:
        """A model value as displayed, with the hover's decimals (``fmt``)."""
        decimals = len(self.fmt.split(".")[1]) if "." in self.fmt else 0
        return f"{self.to_display(x):.{decimals}f}"

    def from_display(self, y):
        return np.asarray(y, dtype=float) / self.scale if not np.isscalar(y) else float(y) / self.scale


_FORCE_NOTE = "dimensionless mesh force"


@dataclass(frozen=True, eq=False)
class DisplayUnits:
    """The axes of one unit system. Build with :data:`DIMENSIONLESS` or :meth:`physical`."""

    kind: str
    frequency: Axis
    force: Axis
    fd_std: Axis
    fd_mean: Axis
    displacement: Axis
    velocity: Axis
    time: Axis
    amplitude: Axis
    #: pinion speed (physical only): shown beside the mesh frequency (hover, tables)
    speed: Axis | None = None
    system: object = field(default=None)
    #: the load: Tp, or the pinion torque (N·m) that gives it (the operating map's load axis)
    load: Axis = field(default=Axis("Tp", "–", note="dimensionless load", fmt="0.000"))

    @classmethod
    def physical(cls, system) -> "DisplayUnits":
        """SI-based axes of a :class:`~hypoid.model.units.PhysicalSystem`."""

        if not isinstance(system, PhysicalSystem):
            raise ValidationError("system", f"expected a PhysicalSystem, got {type(system).__name__}")
        hz = system.omega_n / (2.0 * math.pi)
        newton, b = system.force_scale, system.backlash
        return cls(
            kind="physical",
            frequency=Axis("mesh frequency", "Hz", hz, "Hz", fmt="0.0"),
            speed=Axis("pinion speed", "rpm", 60.0 * hz / system.pinion_teeth, "rpm", fmt="0"),
            force=Axis("Fd", "N", newton, "N", note="dynamic mesh force", fmt="0.0"),
            fd_std=Axis("Fd STD", "N", newton, "N", fmt="0.0"),
            fd_mean=Axis("Fd mean", "N", newton, "N", fmt="0.0"),
            displacement=Axis("p", "µm", b * 1e6, "um", note="dynamic transmission error", fmt="0.00"),
            velocity=Axis("p′", "m/s", b * system.omega_n, "m_s", fmt="0.000"),
            time=Axis("t", "ms", 1e3 / system.omega_n, "ms", fmt="0.000"),
            amplitude=Axis("|Fd| amplitude", "N", newton, "N", fmt="0.0"),
            # Tp = lambda_pm T / (b omega_n^2 I_p) (PhysicalSystem.tp): linear in the torque T
            load=Axis("pinion torque", "N·m", b * system.omega_n**2 * system.ip / system.lambda_pm, "Nm",
                      fmt="0.0"),
            system=system)

    @property
    def is_physical(self) -> bool:
        return self.kind == "physical"

    def frequency_text(self, w: float) -> str:
        """'ω/ωn 0.950'; physical: '2466.0 Hz (14796 rpm, ω/ωn 0.950)'."""
        if not self.is_physical:
            return f"ω/ωn {w:.3f}"
        return f"{self.frequency.text(w)} Hz ({self.speed.text(w)} rpm, ω/ωn {w:.3f})"

    def force_text(self, fd: float) -> str:
        """'3.7356'; physical: '37355.7 N'."""
        return self.force.text(fd) + (" N" if self.is_physical else "")

    def axis(self, var: str) -> Axis | None:
        """The axis of a sweep variable (``fd_std``, ``p_max``, ``end_v``, ...); None if it has no
        unit to convert (codes, counts, ratios)."""
        kind = VARIABLE_KINDS.get(var)
        return None if kind is None else getattr(self, kind)


DIMENSIONLESS = DisplayUnits(
    kind="dimensionless",
    frequency=Axis("ω/ωn", "–", fmt="0.000"),
    force=Axis("Fd", "–", note=_FORCE_NOTE),
    fd_std=Axis("Fd STD", "–", note=_FORCE_NOTE),
    fd_mean=Axis("Fd mean", "–", note=_FORCE_NOTE),
    displacement=Axis("p", "half backlash b"),
    velocity=Axis("p′", "b ωn"),
    time=Axis("t", "1/ωn"),
    amplitude=Axis("|Fd| amplitude", "–"),
)

#: Sweep variables with a unit, by the :class:`DisplayUnits` axis they are shown on
#: (``fd_std`` and ``fd_mean`` carry their own titles but the force's scale).
VARIABLE_KINDS = {"fd_std": "fd_std", "fd_mean": "fd_mean", "fd_min": "force", "fd_max": "force",
                  "lfd_mean": "force", "p_min": "displacement", "p_max": "displacement",
                  "end_p": "displacement", "end_v": "velocity"}


def resolve_units(units=None, system=None, tp: float | None = None) -> DisplayUnits:
    """A :class:`DisplayUnits` from what an API call was given.

    ``units``: None or ``"dimensionless"`` (the model's quantities), ``"physical"``, a
    :class:`DisplayUnits`, or a :class:`~hypoid.model.units.PhysicalSystem`.  ``"physical"`` uses
    ``system``, else the paper's Table 1 pair at load ``tp`` (its documented assumptions)."""

    if isinstance(units, DisplayUnits):
        return units
    if isinstance(units, PhysicalSystem):
        return DisplayUnits.physical(units)
    if units is None and system is not None:
        units = "physical"
    if units is None or units == "dimensionless":
        if system is not None:
            raise ValidationError("system", "a physical system needs units='physical'")
        return DIMENSIONLESS
    if units != "physical":
        raise ValidationError("units", f"unknown units {units!r}; expected one of {', '.join(UNIT_KINDS)}")
    if system is None:
        system = PhysicalSystem.table1() if tp is None else PhysicalSystem.table1().at_tp(tp)
    return DisplayUnits.physical(system)


def physical_name(var: str, units: DisplayUnits) -> str:
    """The column / variable name of ``var`` in ``units`` (``fd_std`` -> ``fd_std_N``);
    unchanged for dimensionless units and for variables without a unit."""
    ax = units.axis(var) if units.is_physical else None
    return f"{var}_{ax.suffix}" if ax is not None else var


def physical_dataset(ds, units: DisplayUnits):
    """A sweep dataset with physical twins: every force and displacement variable again in SI
    (``fd_std_N``, ``p_max_um``, ...), coordinates ``mesh_hz`` and ``pinion_rpm`` on
    ``frequency``, and the system in the attributes (``system_json``; netCDF-safe).

    The dimensionless variables stay: they are the model's own results, and what
    :meth:`hypoid.SweepResult.load` reads back."""

    if not units.is_physical:
        raise ValidationError("units", "physical_dataset needs physical units")
    out = ds.copy()
    for var in ds.data_vars:
        ax = units.axis(str(var))
        if ax is not None:
            name = physical_name(str(var), units)
            out[name] = ds[var] * ax.scale
            out[name].attrs.update(long_name=f"{ds[var].attrs.get('long_name', var)}, in {ax.unit}", units=ax.unit)
    w = ds["frequency"].values
    out = out.assign_coords(mesh_hz=("frequency", units.frequency.to_display(w)),
                            pinion_rpm=("frequency", units.speed.to_display(w)))
    out["mesh_hz"].attrs.update(long_name="Mesh frequency ω/2π", units="Hz")
    out["pinion_rpm"].attrs.update(long_name="Pinion speed (one mesh cycle per pinion tooth)", units="rpm")
    s = units.system
    out.attrs.update(units="physical", system_json=json.dumps(s.to_dict()), omega_n=s.omega_n,
                     force_scale_N=s.force_scale, backlash_um=s.backlash * 1e6,
                     fs_N=float(ds.attrs["fs"]) * s.force_scale if "fs" in ds.attrs else s.fs_newton)
    return out


def units_of_dataset(ds) -> DisplayUnits:
    """The units a dataset was written in (:func:`physical_dataset` records its system)."""


    if ds.attrs.get("units") == "physical":
        return DisplayUnits.physical(PhysicalSystem.from_dict(json.loads(ds.attrs["system_json"])))
    return DIMENSIONLESS
