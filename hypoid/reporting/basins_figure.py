"""The basins of attraction as an image: which stable response each start state (p0, p0') reaches.

One colour per attractor of a :func:`hypoid.analysis.basins.basins` dataset (grey for "other",
black for diverged), the attractors' stroboscopic points marked on top (white, one marker shape
per attractor), a legend naming each attractor with its marker, colour and share of the grid.  The image holds the labels themselves (the index into the
dataset's ``attractor`` dimension, -1 other, -2 diverged), coloured by a categorical colour
mapper, so what the page shows can be read back exactly.  Plain Bokeh, data swapped in place.
"""
from __future__ import annotations

import numpy as np
from bokeh.models import ColumnDataSource, HoverTool, LinearColorMapper, Range1d
from bokeh.plotting import figure

from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.numerics.attraction import DIVERGED, OTHER

#: Attractor colours, in the dataset's order (largest Fd STD first).
ATTRACTOR_COLORS = ("#1565c0", "#ef6c00", "#2e7d32", "#c2185b", "#6a1b9a", "#00838f", "#9e9d24", "#5d4037")
OTHER_COLOR = "#bdbdbd"
DIVERGED_COLOR = "#000000"
MARKERS = ("x", "cross", "diamond", "triangle", "square", "star", "hex", "circle_x")


def attractor_names(ds) -> list[str]:
    """One name per attractor of a basins dataset: period, impact type and Fd STD."""
    out = []
    for k in range(ds.sizes.get("attractor", 0)):
        n = int(ds["n_periods"].values[k])
        kind = "period-1" if n == 1 else f"period-{n}"
        out.append(f"{kind} {ds['impact'].values[k]}, Fd STD {float(ds['fd_std'].values[k]):.3g}")
    return out


def palette(n_attractors: int) -> list[str]:
    """Colours of labels -2 (diverged), -1 (other), 0, 1, ... in that order."""
    cols = [ATTRACTOR_COLORS[k % len(ATTRACTOR_COLORS)] for k in range(n_attractors)]
    return [DIVERGED_COLOR, OTHER_COLOR, *cols]


class BasinsFigure:
    """The basin image of a basins dataset in ``units``; :meth:`update` swaps the data."""

    def __init__(self, units: DisplayUnits = DIMENSIONLESS, height: int = 420):
        self.units = units
        self._ds = None
        self.figure = fig = figure(height=height, sizing_mode="stretch_width", x_range=Range1d(0, 1),
                                   y_range=Range1d(0, 1), tools="pan,wheel_zoom,box_zoom,reset,save",
                                   name="basins-figure", toolbar_location="above")
        self.mapper = LinearColorMapper(palette=palette(1), low=DIVERGED - 0.5, high=0.5)
        self.image_source = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []},
                                             name="basins-image")
        self.image = fig.image("image", x="x", y="y", dw="dw", dh="dh", source=self.image_source,
                               color_mapper=self.mapper)
        self.points_source = ColumnDataSource({"p": [], "v": [], "name": [], "marker": []}, name="basins-attractors")
        self.points = fig.scatter("p", "v", source=self.points_source, marker="marker", size=13,
                                  line_color="white", fill_color="white", line_width=2.5)
        # legend rows: each attractor's marker in its basin's colour
        self.swatch_source = ColumnDataSource({"p": [], "v": [], "color": [], "label": [], "marker": []})
        self.swatches = fig.scatter("p", "v", source=self.swatch_source, marker="marker", size=12,
                                    color="color", line_width=2.5, legend_field="label")
        self.legend = fig.legend[0]
        self.legend.label_text_font_size = "8pt"
        fig.add_layout(self.legend, "right")
        fig.add_tools(HoverTool(renderers=[self.points], tooltips=[("attractor", "@name")]))
        self._label()

    def _label(self) -> None:
        u = self.units
        self.figure.xaxis.axis_label = f"initial {u.displacement.quantity}0 ({u.displacement.unit})"
        self.figure.yaxis.axis_label = f"initial {u.velocity.quantity}0 ({u.velocity.unit})"

    def update(self, ds) -> None:
        """Show the basins dataset ``ds`` (None: empty)."""
        self._ds = ds
        fig, u = self.figure, self.units
        if ds is None:
            self.image_source.data = {"image": [], "x": [], "y": [], "dw": [], "dh": []}
            self.points_source.data = {"p": [], "v": [], "name": [], "marker": []}
            self.swatch_source.data = {"p": [], "v": [], "color": [], "label": [], "marker": []}
            return
        n_att = ds.sizes["attractor"]
        names = attractor_names(ds)
        labels = ds["basin"].values.astype(np.int64)
        p0 = u.displacement.to_display(ds["p0"].values)
        v0 = u.velocity.to_display(ds["v0"].values)
        dp = (p0[-1] - p0[0]) / max(p0.size - 1, 1)
        dv = (v0[-1] - v0[0]) / max(v0.size - 1, 1)
        x, y = p0[0] - 0.5 * dp, v0[0] - 0.5 * dv
        w, h = p0[-1] - p0[0] + dp, v0[-1] - v0[0] + dv
        self.mapper.update(palette=palette(n_att), low=DIVERGED - 0.5, high=n_att - 0.5)
        # Bokeh images are indexed [row = y, column = x]: the (p0, v0) array transposed
        self.image_source.data = {"image": [labels.T.astype(np.float64)], "x": [x], "y": [y], "dw": [w], "dh": [h]}
        pts = {"p": [], "v": [], "name": [], "marker": []}
        for k in range(n_att):
            m = int(ds["n_periods"].values[k])
            pts["p"] += list(u.displacement.to_display(ds["attractor_p"].values[k, :m]))
            pts["v"] += list(u.velocity.to_display(ds["attractor_v"].values[k, :m]))
            pts["name"] += [names[k]] * m
            pts["marker"] += [MARKERS[k % len(MARKERS)]] * m
        self.points_source.data = pts
        share = [float(f) for f in ds["fraction"].values]
        labels_text = [f"{names[k]}: {100 * share[k]:.1f} %" for k in range(n_att)]
        colors = palette(n_att)[2:]
        markers = [MARKERS[k % len(MARKERS)] for k in range(n_att)]
        if (labels == OTHER).any():
            labels_text.append(f"other: {100 * ds.attrs['fraction_other']:.1f} %")
            colors.append(OTHER_COLOR)
            markers.append("square")
        if (labels == DIVERGED).any():
            labels_text.append(f"diverged: {100 * ds.attrs['fraction_diverged']:.1f} %")
            colors.append(DIVERGED_COLOR)
            markers.append("square")
        # legend swatches: glyphs without a position (NaN draws nothing) whose legend rows remain
        self.swatch_source.data = {"p": np.full(len(colors), np.nan), "v": np.full(len(colors), np.nan),
                                   "color": colors, "label": labels_text, "marker": markers}
        fig.x_range.update(start=x, end=x + w)
        fig.y_range.update(start=y, end=y + h)

    def set_units(self, units: DisplayUnits) -> None:
        self.show(self._ds, units)

    def show(self, ds, units: DisplayUnits) -> None:
        """:meth:`update` with ``ds`` in ``units``."""
        self.units = units
        self._label()
        self.update(ds)

    def plotted(self) -> dict:
        """What the figure shows (for tests): labels as ``(p0, v0)``, legend texts, marked points."""
        img = self.image_source.data["image"]
        return {"labels": np.asarray(img[0]).T if img else None,
                "legend": list(self.swatch_source.data["label"]),
                "points": {k: list(v) for k, v in self.points_source.data.items()}}
