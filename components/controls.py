"""The sidebar: load case, damping, every mesh harmonic, frequency grid and integrator.

Widgets write to a shared :class:`~components.parameters.SweepParameters` only on release
(``value_throttled``), so dragging a slider does not queue a sweep per pixel; the parameters
write back to the widgets' ``value`` (which does not fire ``value_throttled``, so no loops).

:class:`TableControls` uploads a mesh table (tooth contact analysis): parsed in memory by
:meth:`hypoid.MeshTable.from_bytes` (nothing is written on the server), held by this session's
parameters only; a bad file is refused with the validation message and changes nothing.
"""
from __future__ import annotations

import math

import panel as pn
import param
from panel.viewable import Viewer

import hypoid
from hypoid.model.mesh import PHASE_LIMIT, QUANTITY_INFO
from hypoid.model.tables import MAX_TABLE_BYTES, MeshTable

from .lifecycle import release_links
from .parameters import (MAX_UI_HARMONICS, QUANTITIES, SYMBOLS, SweepParameters, amp_name, phase_name)
from .text import literal, markdown_literal


class ReleasedFloatSlider(pn.widgets.FloatSlider):
    """A float slider whose release reaches the server's handlers at once.

    A served Panel widget waits 50 ms before handling a change from the page (``Syncable._debounce``),
    to gather changes that arrive together; a slider's release is one change (``value``, then
    ``value_throttled`` 1-2 ms later, handled together either way), and those 50 ms stood before
    every sweep of a load or damping step (measured in the served page's timeline).  Panel's own
    ``_priority_changes`` hook handles the listed properties without the wait (as its ``Tabulator``
    does for edits).  While dragging, ``value`` changes move the slider only: the parameters
    follow ``value_throttled``."""

    _priority_changes = ["value", "value_throttled"]


class ReleasedRangeSlider(pn.widgets.RangeSlider):
    """A range slider whose release reaches the server at once (see :class:`ReleasedFloatSlider`)."""

    _priority_changes = ["value", "value_throttled"]

#: Slider ranges per quantity (soft: what the slider spans; the typed value may go to the
#: engine's hard bounds from ``hypoid.model.mesh.QUANTITY_INFO``).
AMP_SLIDER = {"lambda_p": (0.0, 0.05, 0.0005), "lambda_g": (0.0, 0.05, 0.0005),
              "k": (0.0, 0.3, 0.001), "e": (0.0, 2.0, 0.01)}
UNITS = {"lambda_p": "–", "lambda_g": "–", "k": "–", "e": "half backlash b"}
TITLES = {"lambda_p": "Pinion radius λp(t)", "lambda_g": "Gear radius λg(t)",
          "k": "Mesh stiffness k(t)", "e": "Transmission error e(t)"}
RESOLUTIONS = [0.05, 0.02, 0.01, 0.005, 0.0025]
#: A preset button per table load up to this many loads (more would not fit the sidebar; the
#: slider still reaches every load).
MAX_PRESETS = 8
TABLE_HELP = ("CSV or JSON, one row per load: `tp`, `eta`, `<q>_a<n>`, `<q>_phase<n>_pi` (q = lambda_p, "
              f"lambda_g, k, e; phases × π rad), at most {MAX_TABLE_BYTES // 1000} kB. Held for this session only "
              "and not in the URL: a shared link opens on Table 2.")


def load_step(table: MeshTable) -> float:
    """The load slider's step: a power of ten, about a hundredth of the table's range (0.01 for
    Table 2's 0.99–3.27)."""
    lo, hi = table.tp_range
    return 10.0 ** math.floor(math.log10((hi - lo) / 100))


class HarmonicControls(Viewer):
    """Amplitude and phase sliders of every harmonic of one mesh quantity."""

    quantity = param.Selector(objects=list(QUANTITIES))
    params = param.ClassSelector(class_=SweepParameters)
    defer = param.Callable(default=None, doc="""
        Called with the sliders' update when the harmonics change (the dashboard's
        ``SweepRunner.after_landing``: the sliders follow a load step once its sweep has landed);
        None: at once.""")

    def __init__(self, **kw):
        super().__init__(**kw)
        q = self.quantity
        self._rows = pn.Column(sizing_mode="stretch_width", margin=0)
        self.add = add = pn.widgets.Button(label="+ harmonic", color="light", width=95, margin=(2, 4))
        self.remove = remove = pn.widgets.Button(label="− harmonic", color="light", width=95, margin=(2, 4))
        add.on_click(lambda _: self.params.add_harmonic(q))
        remove.on_click(lambda _: self.params.remove_harmonic(q))
        self._sliders: list[tuple[pn.widgets.EditableFloatSlider, pn.widgets.EditableFloatSlider]] = []
        self._layout = pn.Card(self._rows, pn.Row(add, remove), title=TITLES[q], collapsed=q != "k",
                               sizing_mode="stretch_width", margin=(4, 0))
        self._stale = False  # the harmonics changed while the card was collapsed
        self._rebuild()
        # after the watchers of default precedence: the change's sweep is requested by then
        self.params.param.watch(self._on_change, [amp_name(q), phase_name(q)], precedence=1)
        self._layout.param.watch(self._on_collapsed, ["collapsed"])

    def _on_change(self, *events) -> None:
        if self.defer is None or len(self.params.harmonics(self.quantity)[0]) != len(self._sliders):
            self._sync()  # (a harmonic added or removed: its slider appears at once)
        else:
            self.defer(self._sync)

    def _rebuild(self) -> None:
        q = self.quantity
        amps, phs = self.params.harmonics(q)
        lo, hi, step = AMP_SLIDER[q]
        hard = QUANTITY_INFO[q][1]
        release_links(*self._rows.objects)  # the old sliders leave the page for good
        self._sliders, rows = [], []
        for n, (a, ph) in enumerate(zip(amps, phs)):
            amp = pn.widgets.EditableFloatSlider(
                label=f"{SYMBOLS[q]} amplitude a{n + 1} ({UNITS[q]})", value=a, start=lo, end=max(hi, a),
                step=step, fixed_start=hard[0], fixed_end=hard[1], format="0.0000", sizing_mode="stretch_width")
            phase = pn.widgets.EditableFloatSlider(
                label=f"{SYMBOLS[q]} phase φ{n + 1} (× π rad)", value=ph, start=min(-1.0, ph), end=max(1.0, ph),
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
        # A collapsed card's sliders are not on show: they follow when it opens.  A load step
        # moves every quantity's harmonics, and each slider update costs the server Panel's
        # restyling and the page a message, while the step's sweep runs (it waits for the GIL).
        if self._layout.collapsed:
            self._stale = True
            return
        self._stale = False
        amps, phs = self.params.harmonics(self.quantity)
        if len(amps) != len(self._sliders):
            self._rebuild()
            return
        for (amp, phase), a, ph in zip(self._sliders, amps, phs):
            amp.end, phase.start, phase.end = max(amp.end, a), min(phase.start, ph), max(phase.end, ph)
            amp.value, phase.value = a, ph

    def _on_collapsed(self, event) -> None:
        if not event.new and self._stale:
            self._sync()

    def __panel__(self):
        return self._layout


class TableControls(Viewer):
    """The mesh table the session runs on: an upload (CSV or JSON), its name, and "Use Table 2"."""

    params = param.ClassSelector(class_=SweepParameters)
    error = param.String(default="", doc="Why the last upload was refused ('' if it was not)")

    def __init__(self, **kw):
        super().__init__(**kw)
        self.upload = self._new_upload()
        self._slot = pn.Column(self.upload, sizing_mode="stretch_width", margin=0)
        self.status = pn.pane.Markdown(self._status_text(), margin=(0, 5), css_classes=["table-status"])
        self.default = pn.widgets.Button(label="Use Table 2", color="default", sizing_mode="stretch_width",
                                         disabled=self.params.table == hypoid.default_table())
        self.default.on_click(lambda _: self.use_default())
        self.alert = pn.pane.Alert(literal(self.param.error), alert_type="danger",
                                   visible=pn.bind(bool, self.param.error),
                                   sizing_mode="stretch_width", css_classes=["table-alert"])
        self.params.param.watch(self._show, ["table"])
        self._layout = pn.Column(
            pn.pane.Markdown("**Mesh table (tooth contact analysis)**", margin=(0, 5)), self.status, self._slot,
            pn.pane.Markdown(TABLE_HELP, margin=(0, 5), styles={"font-size": "85%"}), self.alert, self.default,
            sizing_mode="stretch_width")

    def _new_upload(self) -> pn.widgets.FileInput:
        w = pn.widgets.FileInput(accept=".csv,.json", sizing_mode="stretch_width", css_classes=["table-upload"])
        w.param.watch(self._on_upload, ["value"])
        return w

    def _fresh_upload(self) -> None:
        # a new input: the browser fires no change when the same file is chosen again (a fixed
        # file after a refusal, or the last table after "Use Table 2"), and a widget's value
        # cannot be cleared from Python
        self.upload = self._new_upload()
        self._slot.objects = [self.upload]

    def _on_upload(self, event) -> None:
        if event.new is not None:
            self.load(event.new, self.upload.filename or "table.csv")

    def load(self, data: bytes, filename: str) -> bool:
        """Parse ``data`` (a file named ``filename``) and make it the session's table; False, with
        the validation message in ``error`` and nothing else changed, if it is refused."""
        try:
            self.params.use_table(MeshTable.from_bytes(data, filename))
        except hypoid.ValidationError as err:
            self.error = f"Mesh table not loaded — {err}. The current table and result are kept."
            self._fresh_upload()
            return False
        self.error = ""
        return True

    def use_default(self) -> None:
        """Back to the paper's Table 2 (the load kept if inside its range)."""
        self.error = ""
        self.params.use_table(None)
        self._fresh_upload()

    def _status_text(self) -> str:
        t = self.params.table
        if t == hypoid.default_table():
            return "Table 2 of Wang & Lim (2011)"
        return "Uploaded: " + markdown_literal(t.describe())

    def _show(self, *events) -> None:
        self.status.object = self._status_text()
        self.default.disabled = self.params.table == hypoid.default_table()

    def __panel__(self):
        return self._layout


class Controls(Viewer):
    """All inputs of the dashboard, bound to one :class:`SweepParameters`."""

    params = param.ClassSelector(class_=SweepParameters)
    defer = param.Callable(default=None, doc="When the mesh-harmonic sliders follow the parameters "
                                             "(see :attr:`HarmonicControls.defer`)")

    def __init__(self, **kw):
        super().__init__(**kw)
        p = self.params
        self.table = TableControls(params=p)
        self._loads = self._preset_loads()
        self.preset = pn.widgets.RadioButtonGroup(label="Table load", options=list(self._loads),
                                                  value=self._preset_label(), color="primary",
                                                  variant="outline", sizing_mode="stretch_width",
                                                  visible=bool(self._loads))
        self.preset.param.watch(self._on_preset, "value")
        self.tp = ReleasedFloatSlider.from_param(p.param.tp, step=load_step(p.table), throttled=True,
                                                 sizing_mode="stretch_width", css_classes=["tp-slider"])
        self.zeta = ReleasedFloatSlider.from_param(p.param.zeta, step=0.005, throttled=True,
                                                   sizing_mode="stretch_width")
        self.reset = pn.widgets.Button(label="Reset mesh to the table at this load", color="default",
                                       sizing_mode="stretch_width")
        self.reset.on_click(lambda _: p.reset_mesh())
        self.harmonics = {q: HarmonicControls(quantity=q, params=p, defer=self.defer) for q in QUANTITIES}
        self.w_range = ReleasedRangeSlider(label="Frequency range ω/ωn (–)", start=0.05, end=4.0, step=0.05,
                                           value=(p.w_min, p.w_max), sizing_mode="stretch_width")
        self.w_range.param.watch(lambda e: p.param.update(w_min=e.new[0], w_max=e.new[1]), "value_throttled")
        self.w_step = pn.widgets.Select(label="Resolution Δω/ωn (–)", options=self._resolutions(),
                                        value=p.w_step, sizing_mode="stretch_width")
        self.w_step.param.watch(lambda e: setattr(p, "w_step", e.new), "value")
        self.method = pn.widgets.RadioButtonGroup.from_param(p.param.method, sizing_mode="stretch_width")
        p.param.watch(self._sync, ["table", "tp", "w_min", "w_max", "w_step"])
        self._layout = pn.Column(
            self.table,
            pn.pane.Markdown("**Load case** — a row of the mesh table, or any load in between (interpolated "
                             "mesh)", margin=(8, 5, 0, 5)),
            self.preset, self.tp, self.zeta,
            pn.pane.Markdown("**Mesh harmonics** — defaults from the selected load", margin=(8, 5, 0, 5)),
            *self.harmonics.values(), self.reset,
            pn.pane.Markdown("**Frequency sweep**", margin=(8, 5, 0, 5)),
            self.w_range, self.w_step, pn.pane.Markdown("Integrator", margin=(0, 5)), self.method,
            sizing_mode="stretch_width")

    def _preset_loads(self) -> dict[str, float]:
        """Button label -> load of every table row ({} for a table of more than MAX_PRESETS)."""
        rows = self.params.table.rows()
        if len(rows) > MAX_PRESETS:
            return {}
        labels = [f"{t:g}" for t in rows]
        if len(set(labels)) < len(labels):  # rows closer than %g shows
            labels = [repr(t) for t in rows]
        return dict(zip(labels, rows))

    def _preset_label(self):
        for label, t in self._loads.items():
            if abs(self.params.tp - t) < 1e-9:
                return label
        return None

    def _resolutions(self):
        opts = sorted(set(RESOLUTIONS) | {float(self.params.w_step)}, reverse=True)
        return {f"{s:g}": s for s in opts}

    def _on_preset(self, event):
        if event.new is not None and event.new in self._loads:
            self.params.tp = self._loads[event.new]

    def _sync(self, *events):
        p = self.params
        if "table" in {e.name for e in events}:  # new loads: the buttons and the slider's step
            self._loads = self._preset_loads()
            self.tp.step = load_step(p.table)
            self.preset.param.update(options=list(self._loads), value=self._preset_label(),
                                     visible=bool(self._loads))
        self.preset.value = self._preset_label()
        self.w_range.value = (p.w_min, p.w_max)
        if p.w_step not in self.w_step.options.values():
            self.w_step.options = self._resolutions()
        self.w_step.value = p.w_step

    def __panel__(self):
        return self._layout
