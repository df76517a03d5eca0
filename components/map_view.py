"""The "Operating map" tab: the map over (mesh frequency, load), the (ζ, Tp) plane, the controls.

The figures are :class:`hypoid.reporting.map_figure.MapFigure` and ``ZetaLoadFigure`` (the report
draws the same ones), updated in place from :class:`components.map_runner.MapRunner`'s dataset,
so a refinement replaces the cells without resetting the zoom.  A click on a cell moves the
dashboard to that load (the Tp slider) and the inspector to that frequency and branch.
"""
from __future__ import annotations

import io

import panel as pn
import param
from bokeh import events
from panel.viewable import Viewer

from hypoid.analysis.operating_map import zeta_series
from hypoid.reporting.map_columns import VIEW_LABELS, VIEWS, nearest_cell
from hypoid.reporting.map_figure import MapFigure, ZetaLoadFigure

from .map_runner import MapRunner
from .parameters import PointSelection, SweepParameters, case_from_key
from .document import combined, on_document
from .text import literal
from .units_controls import DisplaySettings

HELP = ("Each cell is one point of the up or down sweep at that load (a row = one load's sweeps), coloured "
        "by impact type as in the spectra; hatched: hysteresis (up ≠ down). Lines: Fd STD / Fs = 1 dashed "
        "(the paper's jump criterion), the exact grazing and fold curves, the cusp ★ where the jump ends and "
        "the critical load Tp*. The map refines from 12 to 48 loads in the background. Click a cell to move "
        "the load there and inspect that point.")


class MapState(param.Parameterized):
    """What the tab shows (URL-synced with the tab itself)."""

    tab = param.Selector(default="spectra", objects=["spectra", "map", "gallery", "bifurcation"],
                         doc="The dashboard's tab")
    view = param.Selector(default="worst", objects=list(VIEWS), label="Cells show")


class OperatingMapView(Viewer):
    """The tab's content; ``active`` (set by the dashboard) says whether the tab is shown, and
    maps are computed only while it is or once it was."""

    runner = param.ClassSelector(class_=MapRunner)
    params = param.ClassSelector(class_=SweepParameters)
    selection = param.ClassSelector(class_=PointSelection)
    display = param.ClassSelector(class_=DisplaySettings)
    state = param.ClassSelector(class_=MapState)
    active = param.Boolean(default=False, doc="The tab is (or was) opened: the map is computed")

    def __init__(self, **kw):
        kw.setdefault("runner", MapRunner())
        kw.setdefault("state", MapState())
        super().__init__(**kw)
        units = self.display.current
        self.map = MapFigure(units=units, view=self.state.view)
        self.zeta = ZetaLoadFigure(units=units)
        self.map.figure.on_event(events.Tap, lambda e: self.on_tap(e.x, e.y))
        self.view_buttons = pn.widgets.RadioButtonGroup(
            options={VIEW_LABELS[v]: v for v in VIEWS}, value=self.state.view, color="primary", variant="outline",
            css_classes=["map-view"])
        self.view_buttons.link(self.state, value="view", bidirectional=True)
        self.download = pn.widgets.FileDownload(callback=self._netcdf, filename="operating_map.nc",
                                                label="Download map (netCDF)", css_classes=["map-download"],
                                                color="primary", variant="outline", width=200)
        self.status = pn.pane.Markdown(literal(self.runner.param.status), css_classes=["map-status"],
                                       sizing_mode="stretch_width", margin=(8, 10, 0, 10))
        self.alert = pn.pane.Alert(literal(self.runner.param.error), alert_type="warning",
                                   visible=pn.bind(bool, self.runner.param.error), sizing_mode="stretch_width",
                                   css_classes=["map-alert"])
        self.panes = [pn.pane.Bokeh(self.map.figure, sizing_mode="stretch_width"),
                      pn.pane.Bokeh(self.zeta.figure, width=380)]
        self._layout = pn.Column(
            pn.Row(self.view_buttons, self.download, self.status, sizing_mode="stretch_width"), self.alert,
            self.panes[0],
            pn.Row(self.panes[1], pn.pane.Markdown(HELP, sizing_mode="stretch_width", margin=(20, 10))),
            sizing_mode="stretch_width")
        self.runner.param.watch(self._on_map, ["dataset", "boundary"])
        self.runner.param.watch(self._on_status, ["status"])
        self.state.param.watch(lambda e: self._apply(lambda: self.map.set_view(e.new)), ["view"])
        self.display.param.watch(self._on_units, ["current"])
        self.params.param.watch(self._on_load, ["tp", "zeta"])
        self.param.watch(self._on_active, ["active"])
        self._draw_zeta()

    # -- requests ----------------------------------------------------------------------------
    def request(self, key: tuple) -> None:
        """A new parameter set: recompute the map if it changes it (only once the tab was opened)."""
        if self.active:
            self.runner.request(key)

    def _on_active(self, *events) -> None:
        if self.active:
            self._on_load()
            self.runner.request(self.params.key())

    # -- drawing (data only) -----------------------------------------------------------------
    def _apply(self, fn) -> None:
        def edit():
            with combined(self.map.figure):  # labels, ranges and cells reach the page together
                fn()
        on_document(self.map.figure, edit)
        pn.io.push_notebook(*self.panes)

    def _on_map(self, *events) -> None:
        ds, boundary = self.runner.dataset, self.runner.boundary

        def draw():
            self.map.update(ds)
            self.map.update_boundary(boundary)
            self.map.set_load(self.params.tp)
            self.map.set_status(self._title())
        self._apply(draw)

    def _on_status(self, *events) -> None:
        self._apply(lambda: self.map.set_status(self._title()))

    def _title(self) -> str:
        # The dataset drawn, not the runner's latest: a status edit queued before a new map's draw
        # runs after the runner holds it, and would name its damping above the old cells.
        ds = self.map.shown
        shown = "Operating map" if ds is None else (
            f"Operating map, ζ {float(ds['zeta']):g} — {VIEW_LABELS[self.state.view]}")
        return f"{shown} · {self.runner.status}" if self.runner.status else shown

    def _on_units(self, *events) -> None:
        units = self.display.current

        def relabel():
            self.map.set_units(units)
            self.zeta.set_units(units)
        self._apply(relabel)

    def _on_load(self, *events) -> None:
        if self.active:  # else drawn when the tab is first opened (a slider step pays for visible views)
            self._apply(lambda: (self.map.set_load(self.params.tp), self._draw_zeta()))

    def _draw_zeta(self) -> None:
        try:
            case = case_from_key(self.params.key())
            series = zeta_series(case, self.params.w_min, self.params.w_max)
        except Exception:  # an invalid parameter set: no series, the controls say why
            series = None
        self.zeta.update(series, self.params.zeta, self.params.tp)
        self.zeta.figure.title.text = ("Where jumps end, over the damping" if series is not None else
                                       "Tp*(ζ) is shipped for Table 2 over ω/ωn 0.1–2.5 only")

    # -- interaction -------------------------------------------------------------------------
    def on_tap(self, x, y) -> None:
        """A click at (``x``, ``y``) in the axes' units: the load and the inspector move to that cell."""
        ds = self.runner.dataset
        if ds is None or x is None or y is None:
            return
        w, tp = self.map.to_model(float(x), float(y))
        tp, w = nearest_cell(ds, w, tp)
        lo, hi = self.params.param.tp.bounds
        i_w = int(abs(ds["frequency"].values - w).argmin())
        i_tp = int(abs(ds["tp"].values - tp).argmin())
        branch = "down" if self.state.view == "down" or (
            self.state.view == "worst" and ds["impact"].values[i_tp, 1, i_w] > ds["impact"].values[i_tp, 0, i_w]) \
            else "up"
        self.selection.param.update(branch=branch, w=w)
        self.params.tp = min(max(round(tp, 6), lo), hi)

    def _netcdf(self):
        return io.BytesIO(self.runner.netcdf())

    def __panel__(self):
        return self._layout
