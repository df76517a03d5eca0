"""The units switch: dimensionless or physical axes, and the gear pair the physical ones are of.

:class:`DisplaySettings` is state only: the switch, the pair (a :class:`hypoid.PhysicalSystem`,
Table 1 by default) and ``current``, the :class:`hypoid.model.display.DisplayUnits` every view draws in.
Views watch ``current``; a change relabels and rescales what they show from the results they
already hold, so it never starts a sweep (the run key does not contain it).
:class:`UnitsControls` is its sidebar card: the switch, the pair's inputs (SI) and what the
current load Tp means for this pair (the pinion torque, ωn, the frequency scale).
"""
from __future__ import annotations

import panel as pn
import param
from panel.viewable import Viewer

import hypoid
from hypoid.model.display import DIMENSIONLESS, UNIT_KINDS, DisplayUnits
from hypoid.model.units import PhysicalSystem

from .compute import SweepRunner
from .document import watch_behind_redraws
from .parameters import SweepParameters
from .text import markdown_literal

#: The pair's inputs (its torque and zeta come from the load case: Tp and ζ of the sweep).
PAIR_FIELDS = ("ip", "ig", "lambda_pm", "lambda_gm", "kmm", "backlash", "pinion_teeth")
#: A pair whose eta differs from the sweep's by more than this is flagged (the response was
#: computed for the mesh table's eta, not the pair's).
ETA_TOLERANCE = 1e-3


class DisplaySettings(param.Parameterized):
    """The units the dashboard shows its results in (URL-synced: ``units`` and the pair)."""

    units = param.Selector(default="dimensionless", objects=list(UNIT_KINDS), label="Units")
    pair = param.ClassSelector(class_=PhysicalSystem, constant=True,
                               doc="Gear pair of the physical units (its torque and ζ are unused: the load "
                                   "case's Tp and ζ are)")
    current = param.Parameter(default=DIMENSIONLESS, doc="DisplayUnits the views draw in (read only)")

    def __init__(self, **params):
        params.setdefault("pair", PhysicalSystem.table1())
        super().__init__(**params)
        self._refresh()
        self.param.watch(self._refresh, ["units"])
        self.pair.param.watch(self._refresh, list(PAIR_FIELDS))

    def _refresh(self, *events) -> None:
        # a copy: the axes must not change under a view when the inputs change later
        self.current = DisplayUnits.physical(self.pair.copy()) if self.units == "physical" else DIMENSIONLESS

    def system_at(self, tp: float, zeta: float) -> PhysicalSystem:
        """The pair at load ``tp`` and damping ``zeta`` (its torque from ``tp``)."""
        return self.pair.copy(zeta=zeta).at_tp(tp)

    def sync_url(self, url) -> None:
        """Keep the units and the pair in the page's URL (``units=physical&kmm=3e8``) through
        ``url``, a :class:`components.url.UrlState`."""
        url.sync(self, {"units": "units"})
        url.sync(self.pair, {f: f for f in PAIR_FIELDS})  # each value checked alone: a bad one blocks no other


def pair_text(display: DisplaySettings, tp: float, zeta: float, sweep_eta: float | None) -> str:
    """Markdown: what the load means for the pair, the scales, and an eta mismatch if any."""
    try:
        s = display.system_at(tp, zeta)
    except hypoid.ValidationError as err:
        return f"**Gear pair:** {markdown_literal(err)}"
    text = (f"Tp {tp:g} ↔ pinion torque **{s.torque:.1f} N·m** (Fs {s.fs_newton:.0f} N) · ωn {s.omega_n:.0f} rad/s "
            f"· ω/ωn = 1 is {s.mesh_hz(1.0):.1f} Hz mesh, {s.pinion_rpm(1.0):.0f} rpm pinion · "
            f"force scale kmm b = {s.force_scale:.6g} N")
    if sweep_eta is not None and abs(s.eta - sweep_eta) > ETA_TOLERANCE:
        text += (f"\n\n**Note:** this pair has η = {s.eta:.3f}, the sweep η = {sweep_eta:.3f} (mesh table); the "
                 "axes are scaled for this pair, the response is the table's.")
    return text


class UnitsControls(Viewer):
    """Sidebar card: the units switch, the gear-pair inputs and the torque of the current Tp."""

    display = param.ClassSelector(class_=DisplaySettings)
    params = param.ClassSelector(class_=SweepParameters)
    runner = param.ClassSelector(class_=SweepRunner, doc="For the η of the sweep shown (optional)")

    def __init__(self, **kw):
        super().__init__(**kw)
        pair = self.display.pair
        self.switch = pn.widgets.RadioButtonGroup.from_param(self.display.param.units, sizing_mode="stretch_width",
                                                             color="primary", variant="outline",
                                                             css_classes=["units-switch"])
        self.inputs = {}
        for f in PAIR_FIELDS:
            cls = pn.widgets.IntInput if f == "pinion_teeth" else pn.widgets.FloatInput
            w = cls(label=pair.param[f].label, value=getattr(pair, f), sizing_mode="stretch_width",
                    css_classes=[f"pair-{f}"])
            w.param.watch(lambda e, f=f: self._set(f, e), "value")
            self.inputs[f] = w
        self.message = pn.pane.Markdown("", sizing_mode="stretch_width", css_classes=["pair-message"])
        self.info = pn.pane.Markdown("", sizing_mode="stretch_width", css_classes=["pair-info"])
        self._layout = pn.Column(
            pn.pane.Markdown("**Units** — physical: mesh frequency in Hz (pinion rpm in the hover), forces in "
                             "N, transmission error in µm, time in ms", margin=(8, 5, 0, 5)),
            self.switch, self.info,
            pn.Card(*self.inputs.values(), self.message, title="Gear pair (SI; default: Table 1, assumed kmm, b)",
                    collapsed=True, sizing_mode="stretch_width", margin=(4, 0)),
            sizing_mode="stretch_width")
        pair.param.watch(self._sync, list(PAIR_FIELDS))
        self.params.param.watch(self._describe, ["tp", "zeta"])
        if self.runner is not None:
            watch_behind_redraws(self.runner, ["run"], self._describe)
        self._describe()

    def _set(self, field: str, event) -> None:
        try:
            setattr(self.display.pair, field, event.new)
            self.message.object = ""
        except hypoid.ValidationError as err:  # keep the last good value (this re-enters), say why
            self.inputs[field].value = event.old
            self.message.object = f"**Not applied** — {markdown_literal(err)}"

    def _sync(self, *events) -> None:
        for e in events:  # from the URL, or another view
            self.inputs[e.name].value = e.new
        self._describe()

    def _describe(self, *events) -> None:
        run = None if self.runner is None else self.runner.run
        eta = None if run is None else run.case.mesh.eta
        self.info.object = pair_text(self.display, self.params.tp, self.params.zeta, eta)

    def __panel__(self):
        return self._layout
