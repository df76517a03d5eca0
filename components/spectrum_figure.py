"""The spectrum figures as plain Bokeh, updated in place through their data sources.

Why not a HoloViews ``DynamicMap`` like the inspector: on this machine a DynamicMap refresh of
one spectrum overlay costs 75-200 ms on the server's event loop (element updates plus a full
re-scan of the document's ~650 models at the end of each refresh), twice per sweep, which alone
broke the 0.5 s slider-to-spectra budget.  Replacing the data of existing
``ColumnDataSource`` objects is a few milliseconds and touches no model references, and Bokeh
keeps the user's zoom (ranges are ``DataRange1d`` and follow the data until the user zooms).
"""
from __future__ import annotations

import numpy as np
from bokeh.models import ColumnDataSource, DataRange1d, HoverTool, Legend, LegendItem, TapTool
from bokeh.plotting import figure
from bokeh.transform import factor_cmap, factor_mark

from hypoid import ImpactType

from . import plots

TYPE_NAMES = [t.name for t in ImpactType]
_MARKERS = ["circle", "triangle"]
#: Sweep point status (``SweepResult.dataset["status"]``) as shown in the hover and legend.
STATUS_NAMES = {0: "ok", 1: "not converged", 2: "diverged"}
FLAG_COLOR = "#616161"


def marker_columns(result, var: str) -> dict:
    """Columns of the marker source: one row per point and branch."""
    cols = {k: [] for k in ("frequency", "value", "fd_std", "fd_mean", "branch", "type", "label", "status",
                            "fill", "edge")}
    if result is None:
        return cols
    df = plots.points_frame(result)
    names = [ImpactType(int(c)).name for c in df["impact"]]
    # a flagged point (not converged / diverged) is a hollow grey marker labelled by its flag
    status = np.concatenate([result.branch(d)["status"].values for d in result.directions]).astype(int)
    flags = [STATUS_NAMES.get(int(c), "not converged") for c in status]
    labels = [plots.impact_label(ImpactType[n]) if n != "UNKNOWN" else "unknown" for n in names]
    return {"frequency": df["frequency"].to_numpy(), "value": df[var].to_numpy(),
            "fd_std": df["fd_std"].to_numpy(), "fd_mean": df["fd_mean"].to_numpy(),
            "branch": df["branch"].tolist(), "type": names,
            "label": [lab if c == 0 else f for lab, c, f in zip(labels, status, flags)], "status": flags,
            "fill": np.where(status == 0, 1.0, 0.0), "edge": np.where(status == 0, "white", FLAG_COLOR).tolist()}


def branch_columns(result, var: str, branch: str) -> dict:
    if result is None or branch not in result.directions:
        return {"frequency": [], "value": []}
    return {"frequency": result.frequency, "value": result.branch(branch)[var].values}


def span_columns(jumps) -> tuple[dict, dict]:
    spans = plots.hysteresis_spans(jumps)
    return ({"x0": [a for a, _ in spans], "x1": [b for _, b in spans]}, {"x": plots.jump_positions(jumps)})


class SpectrumFigure:
    """One spectrum (``var`` = 'fd_std' or 'fd_mean'): branch lines, impact markers, Fs, jump
    and hysteresis shading, the selected point; ``update`` swaps the data in place."""

    def __init__(self, var: str, x_range=None):
        self.var = var
        label = plots.VARS[var]
        self.figure = fig = figure(height=340, sizing_mode="stretch_width", x_range=x_range or DataRange1d(),
                                   y_range=DataRange1d(), tools="pan,xwheel_zoom,box_zoom,reset,save",
                                   x_axis_label=plots.W_LABEL, y_axis_label=label, name=f"spectrum-{var}",
                                   toolbar_location="above")
        fig.yaxis.axis_label_text_font_size = "9pt"
        fig.xaxis.axis_label_text_font_size = "10pt"
        self.strips = ColumnDataSource({"x0": [], "x1": []})
        self.jump_lines = ColumnDataSource({"x": []})
        fig.vstrip(x0="x0", x1="x1", source=self.strips, fill_color="#ffcc80", fill_alpha=0.35, line_width=0)
        fig.vspan(x="x", source=self.jump_lines, line_color="#e65100", line_dash="dashdot", line_width=1)
        self.lines = {d: ColumnDataSource({"frequency": [], "value": []}) for d in ("up", "down")}
        legend = []
        for d in ("up", "down"):
            r = fig.line("frequency", "value", source=self.lines[d], color="#333333", line_width=1.5,
                         line_dash=plots.BRANCH_DASH[d])
            legend.append(LegendItem(label=f"{d} sweep ({plots.BRANCH_MARKER[d]} markers)", renderers=[r]))
        # Fs as a line across the swept range (not a Span annotation: a glyph shows in the legend)
        self.fs = ColumnDataSource({"frequency": [], "value": []})
        fs_line = fig.line("frequency", "value", source=self.fs, line_color="#555555", line_dash="dashed",
                           line_width=1.5)
        legend.append(LegendItem(label="Fs = (1 + η) Tp", renderers=[fs_line]))
        self.markers = ColumnDataSource(marker_columns(None, var), name=f"markers-{var}")
        labels = [plots.impact_label(t) for t in plots.IMPACTS] + ["unknown", "not converged", "diverged"]
        colors = [plots.IMPACT_COLORS[t] for t in plots.IMPACTS] + [plots.IMPACT_COLORS[ImpactType.UNKNOWN]] \
            + [FLAG_COLOR] * 2
        self.marker_renderer = fig.scatter(
            "frequency", "value", source=self.markers, size=7, line_color="edge", line_width=0.5,
            fill_alpha="fill",
            color=factor_cmap("label", palette=colors, factors=labels),
            marker=factor_mark("branch", markers=_MARKERS, factors=["up", "down"]),
            nonselection_alpha=1.0, selection_alpha=1.0)
        # one legend entry per impact type, grouped by label (only the types present appear)
        legend.append(LegendItem(label={"field": "label"}, renderers=[self.marker_renderer]))
        self.selected = ColumnDataSource({"frequency": [], "value": []})
        sel = fig.scatter("frequency", "value", source=self.selected, size=16, fill_alpha=0, line_color="black",
                          line_width=2)
        legend.append(LegendItem(label="selected point", renderers=[sel]))
        fig.add_layout(Legend(items=legend, label_text_font_size="8pt", spacing=0, click_policy="none"), "right")
        fig.add_tools(HoverTool(renderers=[self.marker_renderer], tooltips=[
            ("ω/ωn", "@frequency{0.000}"), ("branch", "@branch"), ("Fd STD", "@fd_std{0.0000}"),
            ("Fd mean", "@fd_mean{0.0000}"), ("impact type", "@label"), ("status", "@status")]))
        fig.add_tools(TapTool(renderers=[self.marker_renderer], behavior="inspect"))

    def update(self, result, jumps=None) -> None:
        """Show a new sweep (data only; the figure's models stay)."""
        for d, src in self.lines.items():
            src.data = branch_columns(result, self.var, d)
        self.markers.data = marker_columns(result, self.var)
        self.fs.data = ({"frequency": [], "value": []} if result is None else
                        {"frequency": [result.frequency[0], result.frequency[-1]], "value": [result.fs] * 2})
        self.update_jumps(jumps)

    def update_jumps(self, jumps) -> None:
        self.strips.data, self.jump_lines.data = span_columns(jumps)

    def select(self, frequency: float | None, value: float | None) -> None:
        self.selected.data = ({"frequency": [], "value": []} if frequency is None
                              else {"frequency": [frequency], "value": [value]})

    def plotted(self) -> dict:
        """What the figure shows, as numpy arrays (for tests and the benchmark)."""
        return {"lines": {d: {k: np.asarray(v) for k, v in s.data.items()} for d, s in self.lines.items()},
                "markers": {k: np.asarray(v) for k, v in self.markers.data.items()},
                "fs": self.fs.data["value"][0] if len(self.fs.data["value"]) else float("nan"), "hysteresis": dict(self.strips.data), "jumps": list(self.jump_lines.data["x"]),
                "selected": dict(self.selected.data)}
