"""The operating map as Bokeh figures, updated in place (shared by the dashboard and the report).

:class:`MapFigure`: mesh frequency (x) against load (y), each cell coloured by impact type (the
spectra's colours) on the up sweep, the down sweep or the worse of both; hysteresis cells hatched;
Fd STD / Fs contours (1 dashed); the current load as a line; the exact boundary (grazing and fold
curves, cusps, the critical load Tp*) with a legend; hover with both branches.  Like
:class:`~hypoid.reporting.spectrum_figure.SpectrumFigure` it is plain Bokeh whose data sources are
replaced, so a refinement (a new dataset) keeps the user's zoom.  :class:`ZetaLoadFigure` is the
small (zeta, Tp) plane with Tp*(zeta), Tp_g(zeta) and the current point.  :func:`map_overlay`
draws the same columns with HoloViews for a notebook (``ds.hypoid.plot()``).
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr
from bokeh.models import ColumnDataSource, DataRange1d, HoverTool, Legend, LegendItem, TapTool
from bokeh.plotting import figure
from bokeh.transform import factor_cmap

from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.reporting import map_columns as mc
from hypoid.reporting.plots import CANVAS, rescale_range

STYLE = {"grazing": ("#00897b", "solid", "grazing curve (impacts below / left of it)"),
         "fold": ("#6a1b9a", "solid", "fold curves (jump edges)"),
         "critical": ("#6a1b9a", "dashdot", "critical load Tp* (no jump above)"),
         "grazing_load": ("#00897b", "dotted", "grazing load Tp_g (linear above)"),
         "back_grazing_load": ("#e65100", "dashed", "back-side grazing load Tp_b (no rattle on both flanks above)")}
LOAD_COLOR = "#000000"


class MapFigure:
    """The operating map of one dataset (:meth:`update`), in ``units`` and ``view``."""

    def __init__(self, units: DisplayUnits = DIMENSIONLESS, view: str = "worst", height: int = 460,
                 interactive: bool = True):
        self.units, self.view = units, view
        self._shown = {"ds": None, "boundary": None, "load": None}
        self.figure = fig = figure(height=height, sizing_mode="stretch_width", x_range=DataRange1d(),
                                   y_range=DataRange1d(), name="operating-map", toolbar_location="above",
                                   tools="pan,wheel_zoom,box_zoom,reset,save" if interactive else "save")
        fig.xaxis.name, fig.yaxis.name = "xaxis-map", "yaxis-map"
        fig.title.text = "Operating map"
        self.cells = ColumnDataSource(mc.cell_columns(None), name="map-cells")
        self.cell_renderer = fig.quad(left="left", right="right", bottom="bottom", top="top", source=self.cells,
                                      line_alpha=0, fill_alpha=0.9, nonselection_fill_alpha=0.9,
                                      color=factor_cmap("label", palette=mc.CELL_COLORS, factors=mc.CELL_LABELS))
        fig.x_range.renderers = fig.y_range.renderers = [self.cell_renderer]  # the curves never widen the view
        self.hatch = ColumnDataSource({k: [] for k in ("left", "right", "bottom", "top")}, name="map-hysteresis")
        hatch = fig.quad(left="left", right="right", bottom="bottom", top="top", source=self.hatch, fill_alpha=0,
                         line_color="#212121", line_width=0.4, line_alpha=0.5, hatch_pattern="/",
                         hatch_color="#212121", hatch_alpha=0.55, hatch_scale=7)
        self.contours = {lvl: ColumnDataSource({"xs": [], "ys": []}, name=f"map-contour-{lvl:g}")
                         for lvl in mc.CONTOUR_LEVELS}
        legend = [LegendItem(label={"field": "label"}, renderers=[self.cell_renderer]),
                  LegendItem(label="hysteresis (up ≠ down)", renderers=[hatch])]
        for lvl, src in self.contours.items():
            r = fig.multi_line("xs", "ys", source=src, line_color="#212121", line_width=2 if lvl == 1 else 1,
                               line_dash="dashed" if lvl == 1 else "solid", line_alpha=0.9)
            legend.append(LegendItem(label=f"Fd STD / Fs = {lvl:g}", renderers=[r]))
        self.curves = {k: ColumnDataSource({"xs": [], "ys": []}, name=f"map-{k}") for k in ("grazing", "fold")}
        self.lines = {k: ColumnDataSource({"x": [], "y": [], "tp": []}, name=f"map-{k}")
                      for k in ("critical", "grazing_load")}
        self.boundary_legend = []
        for k, src in self.curves.items():
            color, dash, label = STYLE[k]
            r = fig.multi_line("xs", "ys", source=src, line_color=color, line_width=3, line_dash=dash)
            self.boundary_legend.append(LegendItem(label=label, renderers=[r], visible=False))
        self.cusps = ColumnDataSource({"x": [], "y": [], "w": [], "tp": []}, name="map-cusps")
        cusp = fig.scatter("x", "y", source=self.cusps, marker="star", size=17, fill_color="#ffd600",
                           line_color="black")
        self.boundary_legend.append(LegendItem(label="cusp (the jump ends)", renderers=[cusp], visible=False))
        for k, src in self.lines.items():
            color, dash, label = STYLE[k]
            r = fig.line("x", "y", source=src, line_color=color, line_width=2, line_dash=dash)
            self.boundary_legend.append(LegendItem(label=label, renderers=[r], visible=False))
        self.load = ColumnDataSource({"x": [], "y": []}, name="map-load")
        r = fig.line("x", "y", source=self.load, line_color=LOAD_COLOR, line_width=2.5)
        legend.append(LegendItem(label="current load", renderers=[r]))
        self.legend = Legend(items=legend + self.boundary_legend, label_text_font_size="8pt", spacing=0,
                             click_policy="none")
        fig.add_layout(self.legend, "right")
        self.hover = HoverTool(renderers=[self.cell_renderer])
        fig.add_tools(self.hover)
        if interactive:
            fig.add_tools(TapTool(renderers=[self.cell_renderer], behavior="inspect"))
        self._label()

    def _label(self) -> None:
        u = self.units
        self.figure.xaxis.axis_label = u.frequency.title
        self.figure.yaxis.axis_label = u.load.title
        self.hover.tooltips = mc.map_tooltips(u)

    @property
    def shown(self):
        """The map dataset the cells show (None before the first)."""
        return self._shown["ds"]

    # -- updates (data only) --------------------------------------------------------------------
    def update(self, ds) -> None:
        """Show the map ``ds`` (cells, hysteresis, contours; the load line follows its grid)."""
        self._shown["ds"] = ds
        cells = mc.cell_columns(ds, self.view, self.units)
        self.cells.data = cells
        self.hatch.data = mc.hysteresis_columns(cells)
        cont = mc.contour_columns(ds, self.view, self.units)
        for lvl, src in self.contours.items():
            keep = [i for i, v in enumerate(cont["level"]) if v == lvl]
            src.data = {"xs": [cont["xs"][i] for i in keep], "ys": [cont["ys"][i] for i in keep]}
        self.set_load(self._shown["load"])
        self.update_boundary(self._shown["boundary"])

    def update_boundary(self, boundary: dict | None) -> None:
        """Overlay the exact boundary (:func:`hypoid.analysis.operating_map.boundary_of`; None: clear)."""
        self._shown["boundary"] = boundary
        ds = self._shown["ds"]
        w_range = None if ds is None else (float(ds["frequency"][0]), float(ds["frequency"][-1]))
        cols = mc.boundary_columns(boundary, self.units, w_range)
        for k, src in self.curves.items():
            src.data = cols[k]
        for k, src in self.lines.items():
            src.data = cols[k]
        self.cusps.data = cols["cusps"]
        counts = [len(cols["grazing"]["xs"]), len(cols["fold"]["xs"]), len(cols["cusps"]["x"]),
                  len(cols["critical"]["x"]), len(cols["grazing_load"]["x"])]
        for item, n in zip(self.boundary_legend, counts):
            item.visible = n > 0

    def set_load(self, tp: float | None) -> None:
        """Draw the current load ``tp`` (model units) as a horizontal line."""
        self._shown["load"] = tp
        self.load.data = mc.load_line(self._shown["ds"], tp, self.units)

    def set_view(self, view: str) -> None:
        """Colour the cells by the up sweep, the down sweep or the worse of both."""
        self.view = view
        self.update(self._shown["ds"])

    def set_units(self, units: DisplayUnits) -> None:
        """Relabel and redraw what is shown in ``units`` (nothing is recomputed); a zoomed or
        panned view keeps the same frequencies and loads in view, in the new units."""
        old, self.units = self.units, units
        rescale_range(self.figure.x_range, old.frequency, units.frequency)
        rescale_range(self.figure.y_range, old.load, units.load)
        self._label()
        self.update(self._shown["ds"])

    def set_status(self, text: str) -> None:
        self.figure.title.text = text

    def to_model(self, x: float, y: float) -> tuple[float, float]:
        """A position on the figure (display units) as model (ω/ωn, Tp)."""
        return self.units.frequency.from_display(x), self.units.load.from_display(y)

    def plotted(self) -> dict:
        """What the figure shows, as arrays (tests, benchmarks)."""
        return {"cells": {k: np.asarray(v) for k, v in self.cells.data.items()},
                "load": dict(self.load.data), "title": self.figure.title.text,
                "contours": {lvl: len(s.data["xs"]) for lvl, s in self.contours.items()},
                "boundary": {k: len(s.data["xs"]) for k, s in self.curves.items()}}


class ZetaLoadFigure:
    """The (zeta, Tp) plane: the critical load Tp*(zeta), the grazing load Tp_g(zeta), the back-side
    grazing load Tp_b(zeta) (below it the teeth rattle on both flanks) and the current point."""

    def __init__(self, units: DisplayUnits = DIMENSIONLESS, height: int = 260):
        self.units = units
        self._shown = {"series": None, "point": (None, None)}
        self.figure = fig = figure(height=height, width=360, name="zeta-load", toolbar_location=None,
                                   tools="", title="Where this load jumps, over the damping")
        fig.xaxis.axis_label = "damping ratio ζ (–)"
        self.series = {k: ColumnDataSource({"x": [], "y": []}, name=f"zeta-{k}")
                       for k in ("tp_star", "tp_grazing", "tp_back_grazing")}
        items = []
        for k, style, label in (("tp_star", "critical", "critical load Tp*(ζ)"),
                                ("tp_grazing", "grazing_load", "grazing load Tp_g(ζ)"),
                                ("tp_back_grazing", "back_grazing_load", "back-side grazing Tp_b(ζ)")):
            r = fig.line("x", "y", source=self.series[k], line_color=STYLE[style][0], line_width=2.5,
                         line_dash=STYLE[style][1])
            items.append(LegendItem(label=label, renderers=[r]))
        self.point = ColumnDataSource({"x": [], "y": []}, name="zeta-point")
        r = fig.scatter("x", "y", source=self.point, size=11, fill_color=LOAD_COLOR, line_color="white")
        items.append(LegendItem(label="this case", renderers=[r]))
        fig.add_layout(Legend(items=items, label_text_font_size="8pt", spacing=0, location="top_right"), "center")
        self._label()

    def _label(self) -> None:
        self.figure.yaxis.axis_label = self.units.load.title

    def update(self, series: dict | None, zeta: float | None = None, tp: float | None = None) -> None:
        """``series``: arrays ``zeta``, ``tp_star``, ``tp_grazing``, ``tp_back_grazing`` (None: none
        known for this mesh; a missing array draws no line)."""
        self._shown.update(series=series, point=(zeta, tp))
        fy = self.units.load.to_display
        for k, src in self.series.items():
            if series is None or k not in series:
                src.data = {"x": [], "y": []}
            else:
                ok = np.isfinite(series[k])
                src.data = {"x": series["zeta"][ok], "y": fy(series[k][ok])}
        ok = zeta is not None and tp is not None and math.isfinite(zeta) and math.isfinite(tp)
        self.point.data = {"x": [zeta] if ok else [], "y": [fy(tp)] if ok else []}

    def set_units(self, units: DisplayUnits) -> None:
        self.units = units
        self._label()
        self.update(self._shown["series"], *self._shown["point"])


def map_overlay(ds, view: str = "worst", units: DisplayUnits = DIMENSIONLESS, tp: float | None = None):
    """The operating map as a HoloViews overlay (a notebook's ``ds.hypoid.plot()``): the same
    cells, hysteresis, contours, boundary and load line as :class:`MapFigure`."""
    import holoviews as hv

    from hypoid.analysis.operating_map import boundary_of
    from hypoid.reporting.offline import ensure_holoviews

    ensure_holoviews()  # the options below are the Bokeh backend's
    cells = mc.cell_columns(ds, view, units)
    colors = dict(zip(mc.CELL_LABELS, mc.CELL_COLORS))
    kd = ["left", "bottom", "right", "top"]
    vd = ["label", "x", "y", "type_up", "type_down", "ratio_up", "ratio_down", "hysteresis"]
    rects = hv.Rectangles({k: cells[k] for k in kd + vd}, kdims=kd, vdims=vd).opts(
        color=hv.dim("label").categorize(colors), line_alpha=0, tools=["hover"], xlabel=units.frequency.title,
        ylabel=units.load.title, responsive=True, height=460, show_legend=False,
        title=f"Operating map ({mc.VIEW_LABELS[view]})")
    hyst = mc.hysteresis_columns(cells)
    out = rects * hv.Rectangles({k: hyst[k] for k in kd}, kdims=kd).opts(
        fill_alpha=0, line_color="#212121", line_alpha=0.8, line_width=1)  # outlined (no hatch in HoloViews)
    cont = mc.contour_columns(ds, view, units)
    for lvl in mc.CONTOUR_LEVELS:
        paths = [np.c_[x, y] for x, y, v in zip(cont["xs"], cont["ys"], cont["level"]) if v == lvl]
        out = out * hv.Path(paths, label=f"Fd STD / Fs = {lvl:g}").opts(
            color="#212121", line_width=2 if lvl == 1 else 1, line_dash="dashed" if lvl == 1 else "solid")
    w = ds["frequency"].values
    bc = mc.boundary_columns(boundary_of(ds), units, (float(w[0]), float(w[-1])))
    for k in ("grazing", "fold"):
        color, dash, label = STYLE[k]
        out = out * hv.Path([np.c_[x, y] for x, y in zip(bc[k]["xs"], bc[k]["ys"])], label=label).opts(
            color=color, line_width=3, line_dash=dash)
    out = out * hv.Points((bc["cusps"]["x"], bc["cusps"]["y"]), label="cusp").opts(
        marker="star", size=17, color="#ffd600", line_color="black")
    for k in ("critical", "grazing_load"):
        color, dash, label = STYLE[k]
        out = out * hv.Curve((bc[k]["x"], bc[k]["y"]), label=label).opts(color=color, line_dash=dash, line_width=2)
    line = mc.load_line(ds, ds.attrs.get("case_tp") if tp is None else tp, units)
    out = out * hv.Curve((line["x"], line["y"]), label="current load").opts(color=LOAD_COLOR, line_width=2.5)
    return out.opts(**CANVAS)


@xr.register_dataset_accessor("hypoid")
class MapAccessor:
    """``ds.hypoid.plot(view="worst", units=...)``: an operating-map dataset as a HoloViews overlay."""

    def __init__(self, ds):
        self._ds = ds

    def plot(self, view: str = "worst", units: DisplayUnits = DIMENSIONLESS, tp: float | None = None):
        return map_overlay(self._ds, view, units, tp)
