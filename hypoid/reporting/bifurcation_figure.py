"""The bifurcation diagram: the stroboscopic samples of every sweep point against frequency.

Each point of a sweep keeps p at t = kT over the last K mesh periods of its steady window
(``SweepResult`` variable ``sample_p``).  Plotted against w, a period-m response shows m dots, a
non-periodic one a cloud; up and down sweeps are drawn in their own colour and marker, and
points whose motion is not periodic (chaotic, quasi-periodic, not converged) are hollow, in the
colour of their kind, so they stand out.  Plain Bokeh, data swapped in place (as
:mod:`hypoid.reporting.spectrum_figure`), shared by the dashboard and the offline reports.
"""
from __future__ import annotations

import numpy as np
from bokeh.models import ColumnDataSource, DataRange1d, HoverTool, Legend, LegendItem
from bokeh.plotting import figure

from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.numerics.tangent import MOTION_NAMES, MOTION_PERIODIC

BRANCH_STYLE = {"up": ("circle", "#1565c0"), "down": ("triangle", "#ef6c00")}
#: Colour of the hollow markers of points that are not periodic, per kind of motion.
MOTION_COLORS = {"chaotic": "#c2185b", "quasi_periodic": "#6a1b9a", "not_converged": "#616161",
                 "diverged": "#000000", "none": "#616161"}
_COLS = ("frequency", "value", "w", "motion", "period", "lyapunov", "fill", "line")


def diagram_columns(result, direction: str, units: DisplayUnits = DIMENSIONLESS) -> dict:
    """One row per distinct stroboscopic sample of each point of a branch: frequency and p in
    ``units`` (``w`` keeps ω/ωn), the point's motion, period and exponent, marker fill/line.

    Exact repeats are dropped (a period-m orbit's samples repeat its m points), so the dots per
    frequency are the samples the engine kept, each once."""
    out = {k: [] for k in _COLS}
    if result is None or direction not in result.directions or "sample_p" not in result.dataset:
        return out
    b = result.branch(direction)
    w = result.frequency
    samples = b["sample_p"].values
    motion = b["motion"].values.astype(int)
    period = b["period"].values.astype(int)
    lam = b["lyapunov"].values
    for i in range(w.size):
        vals = np.unique(samples[i][np.isfinite(samples[i])])
        n = vals.size
        periodic = motion[i] == MOTION_PERIODIC
        name = MOTION_NAMES[motion[i]]
        out["frequency"].append(np.full(n, w[i]))
        out["value"].append(vals)
        out["motion"] += [name] * n
        out["period"].append(np.full(n, period[i]))
        out["lyapunov"].append(np.full(n, lam[i]))
        out["fill"].append(np.full(n, 0.9 if periodic else 0.0))
        out["line"] += [BRANCH_STYLE[direction][1] if periodic else MOTION_COLORS.get(name, "#616161")] * n
    cat = {k: (np.concatenate(v) if v and not isinstance(v[0], str) else np.asarray(v))
           for k, v in out.items()}
    cat["w"] = cat["frequency"].copy()
    cat["frequency"] = units.frequency.to_display(cat["frequency"])
    cat["value"] = units.displacement.to_display(cat["value"])
    return {k: cat[k].tolist() if cat[k].dtype.kind in "OU" else cat[k] for k in _COLS}


class BifurcationFigure:
    """p samples against frequency for the up and down sweeps; :meth:`update` swaps the data."""

    def __init__(self, units: DisplayUnits = DIMENSIONLESS, x_range=None, height: int = 340):
        self.units = units
        self._result = None
        self.figure = fig = figure(height=height, sizing_mode="stretch_width", x_range=x_range or DataRange1d(),
                                   y_range=DataRange1d(), tools="pan,wheel_zoom,box_zoom,reset,save",
                                   name="bifurcation-diagram", toolbar_location="above")
        self.sources = {d: ColumnDataSource({k: [] for k in _COLS}, name=f"bifurcation-{d}") for d in BRANCH_STYLE}
        items = []
        renderers = []
        for d, (marker, color) in BRANCH_STYLE.items():
            r = fig.scatter("frequency", "value", source=self.sources[d], marker=marker, size=4,
                            fill_color=color, fill_alpha="fill", line_color="line", line_width=0.8)
            renderers.append(r)
            items.append(LegendItem(label=f"{d} sweep (hollow: not periodic)", renderers=[r]))
        fig.add_layout(Legend(items=items, label_text_font_size="8pt", click_policy="hide"), "right")
        self.hover = HoverTool(renderers=renderers)
        fig.add_tools(self.hover)
        self._label()

    def _label(self) -> None:
        u = self.units
        self.figure.xaxis.axis_label = u.frequency.title
        self.figure.yaxis.axis_label = f"stroboscopic samples of {u.displacement.title}"
        self.hover.tooltips = [(u.frequency.short, f"@frequency{{{u.frequency.fmt}}}"), ("ω/ωn", "@w{0.000}"),
                               (u.displacement.short, "@value{0.0000}"), ("motion", "@motion"),
                               ("period", "@period"), ("λ max", "@lyapunov{0.00000}")]

    def update(self, result) -> None:
        self._result = result
        for d, src in self.sources.items():
            src.data = diagram_columns(result, d, self.units)

    def set_units(self, units: DisplayUnits) -> None:
        self.units = units
        self._label()
        self.update(self._result)

    def plotted(self) -> dict:
        """What the figure shows, as numpy arrays (for tests)."""
        return {d: {k: np.asarray(v) for k, v in s.data.items()} for d, s in self.sources.items()}
