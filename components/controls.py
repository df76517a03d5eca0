"""The sidebar: load case, damping, every mesh harmonic, frequency grid and integrator.

Widgets write to a shared :class:`~components.parameters.SweepParameters` only on release
(``value_throttled``), so dragging a slider does not queue a sweep per pixel; the parameters
write back to the widgets' ``value`` (which does not fire ``value_throttled``, so no loops).
"""
from __future__ import annotations

import math

import panel as pn
import param
from panel.viewable import Viewer

import hypoid
from hypoid.model import PHASE_LIMIT

from .parameters import (MAX_UI_HARMONICS, QUANTITIES, SYMBOLS, SweepParameters, amp_name, phase_name)

#: Slider ranges per quantity (soft: what the slider spans; the typed value may go to the
#: engine's hard bounds from ``hypoid.model.QUANTITY_INFO``).
AMP_SLIDER = {"lambda_p": (0.0, 0.05, 0.0005), "lambda_g": (0.0, 0.05, 0.0005),
              "k": (0.0, 0.3, 0.001), "e": (0.0, 2.0, 0.01)}
UNITS = {"lambda_p": "–", "lambda_g": "–", "k": "–", "e": "half backlash b"}
TITLES = {"lambda_p": "Pinion radius λp(t)", "lambda_g": "Gear radius λg(t)",
          "k": "Mesh stiffness k(t)", "e": "Transmission error e(t)"}
RESOLUTIONS = [0.05, 0.02, 0.01, 0.005, 0.0025]


class HarmonicControls(Viewer):
    """Amplitude and phase sliders of every harmonic of one mesh quantity."""

    quantity = param.Selector(objects=list(QUANTITIES))
    params = param.ClassSelector(class_=SweepParameters)

    def __init__(self, **kw):
        super().__init__(**kw)
        q = self.quantity
        self._rows = pn.Column(sizing_mode="stretch_width", margin=0)
        self.add = add = pn.widgets.Button(name="+ harmonic", button_type="light", width=95, margin=(2, 4))
        self.remove = remove = pn.widgets.Button(name="− harmonic", button_type="light", width=95, margin=(2, 4))
        add.on_click(lambda _: self.params.add_harmonic(q))
        remove.on_click(lambda _: self.params.remove_harmonic(q))
        self._sliders: list[tuple[pn.widgets.EditableFloatSlider, pn.widgets.EditableFloatSlider]] = []
        self._layout = pn.Card(self._rows, pn.Row(add, remove), title=TITLES[q], collapsed=q != "k",
                               sizing_mode="stretch_width", margin=(4, 0))
        self._rebuild()
        self.params.param.watch(self._sync, [amp_name(q), phase_name(q)])

    def _rebuild(self) -> None:
        q = self.quantity
        amps, phs = self.params.harmonics(q)
        lo, hi, step = AMP_SLIDER[q]
        hard = hypoid.model.QUANTITY_INFO[q][1]
        self._sliders, rows = [], []
        for n, (a, ph) in enumerate(zip(amps, phs)):
            amp = pn.widgets.EditableFloatSlider(
                name=f"{SYMBOLS[q]} amplitude a{n + 1} ({UNITS[q]})", value=a, start=lo, end=max(hi, a),
                step=step, fixed_start=hard[0], fixed_end=hard[1], format="0.0000", sizing_mode="stretch_width")
            phase = pn.widgets.EditableFloatSlider(
                name=f"{SYMBOLS[q]} phase φ{n + 1} (× π rad)", value=ph, start=min(-1.0, ph), end=max(1.0, ph),
                step=0.01, fixed_start=-PHASE_LIMIT / math.pi, fixed_end=PHASE_LIMIT / math.pi,
                sizing_mode="stretch_width")
            amp.param.watch(lambda e, n=n: self.params.set_harmonic(q, n, amplitude=e.new), "value_throttled")
            phase.param.watch(lambda e, n=n: self.params.set_harmonic(q, n, phase=e.new), "value_throttled")
            self._sliders.append((amp, phase))
            rows += [amp, phase]
        self._rows.objects = rows
        self.add.disabled = len(amps) >= MAX_UI_HARMONICS
        self.remove.disabled = len(amps) <= 1

    def _sync(self, *events) -> None:
        amps, phs = self.params.harmonics(self.quantity)
        if len(amps) != len(self._sliders):
            self._rebuild()
            return
        for (amp, phase), a, ph in zip(self._sliders, amps, phs):
            amp.end, phase.start, phase.end = max(amp.end, a), min(phase.start, ph), max(phase.end, ph)
            amp.value, phase.value = a, ph

    def __panel__(self):
        return self._layout


class Controls(Viewer):
    """All inputs of the dashboard, bound to one :class:`SweepParameters`."""

    params = param.ClassSelector(class_=SweepParameters)

    def __init__(self, **kw):
        super().__init__(**kw)
        p = self.params
        rows = hypoid.table_loads()
        self.preset = pn.widgets.RadioButtonGroup(name="Table 2 load", options=[f"{t:g}" for t in rows],
                                                  value=self._preset_label(), button_type="primary",
                                                  button_style="outline", sizing_mode="stretch_width")
        self.preset.param.watch(self._on_preset, "value")
        self.tp = pn.widgets.FloatSlider.from_param(p.param.tp, step=0.01, throttled=True,
                                                    sizing_mode="stretch_width", css_classes=["tp-slider"])
        self.zeta = pn.widgets.FloatSlider.from_param(p.param.zeta, step=0.005, throttled=True,
                                                      sizing_mode="stretch_width")
        self.reset = pn.widgets.Button(name="Reset mesh to Table 2 at this load", button_type="default",
                                       sizing_mode="stretch_width")
        self.reset.on_click(lambda _: p.reset_mesh())
        self.harmonics = {q: HarmonicControls(quantity=q, params=p) for q in QUANTITIES}
        self.w_range = pn.widgets.RangeSlider(name="Frequency range ω/ωn (–)", start=0.05, end=4.0, step=0.05,
                                              value=(p.w_min, p.w_max), sizing_mode="stretch_width")
        self.w_range.param.watch(lambda e: p.param.update(w_min=e.new[0], w_max=e.new[1]), "value_throttled")
        self.w_step = pn.widgets.Select(name="Resolution Δω/ωn (–)", options=self._resolutions(),
                                        value=p.w_step, sizing_mode="stretch_width")
        self.w_step.param.watch(lambda e: setattr(p, "w_step", e.new), "value")
        self.method = pn.widgets.RadioButtonGroup.from_param(p.param.method, sizing_mode="stretch_width")
        p.param.watch(self._sync, ["tp", "w_min", "w_max", "w_step"])
        self._layout = pn.Column(
            pn.pane.Markdown("**Load case** — Table 2 rows, or any load in between (interpolated mesh)",
                             margin=(0, 5)),
            self.preset, self.tp, self.zeta,
            pn.pane.Markdown("**Mesh harmonics** — defaults from the selected load", margin=(8, 5, 0, 5)),
            *self.harmonics.values(), self.reset,
            pn.pane.Markdown("**Frequency sweep**", margin=(8, 5, 0, 5)),
            self.w_range, self.w_step, pn.pane.Markdown("Integrator", margin=(0, 5)), self.method,
            sizing_mode="stretch_width")

    def _preset_label(self):
        for t in hypoid.table_loads():
            if abs(self.params.tp - t) < 1e-9:
                return f"{t:g}"
        return None

    def _resolutions(self):
        opts = sorted(set(RESOLUTIONS) | {float(self.params.w_step)}, reverse=True)
        return {f"{s:g}": s for s in opts}

    def _on_preset(self, event):
        if event.new is not None:
            self.params.tp = float(event.new)

    def _sync(self, *events):
        p = self.params
        self.preset.value = self._preset_label()
        self.w_range.value = (p.w_min, p.w_max)
        if p.w_step not in self.w_step.options.values():
            self.w_step.options = self._resolutions()
        self.w_step.value = p.w_step

    def __panel__(self):
        return self._layout
