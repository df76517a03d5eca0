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
from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.numerics.tangent import MOTION_NAMES

from hypoid.reporting import plots

TYPE_NAMES = [t.name for t in ImpactType]
_MARKERS = ["circle", "triangle"]
#: Sweep point status (``SweepResult.dataset["status"]``) as shown in the hover and legend.
STATUS_NAMES = {0: "ok", 1: "not converged", 2: "diverged"}
FLAG_COLOR = "#616161"
#: A point that is not periodic but whose Lyapunov exponent settled is labelled by its motion
#: (``SweepResult`` variable ``motion``), in a colour of its own: chaos stands out.
MOTION_LABELS = {"chaotic": ("chaotic (λ > 0)", "#c2185b"), "quasi_periodic": ("quasi-periodic (λ ≈ 0)", "#6a1b9a")}


_IMPACT_NAMES = np.array([t.name for t in ImpactType], dtype=object)
_IMPACT_LABELS = np.array([plots.impact_label(t) if t != ImpactType.UNKNOWN else "unknown" for t in ImpactType],
                          dtype=object)
_STATUS_LABELS = np.array([STATUS_NAMES[c] for c in range(3)], dtype=object)
_MOTION_NAMES = np.array(list(MOTION_NAMES), dtype=object)


def _scaled(cols: dict, units: DisplayUnits, x: tuple = (), y: tuple = ()) -> dict:
    """``cols`` with the frequency columns ``x`` and force columns ``y`` in ``units`` (a column
    may be an array or a list of arrays, as a multi-line's ``xs``)."""
    out = dict(cols)
    for names, ax in ((x, units.frequency), (y, units.force)):
        for k in names:
            v = out[k]
            if isinstance(v, list) and v and np.ndim(v[0]):  # a multi-line's list of arrays
                out[k] = [ax.to_display(a) for a in v]
            else:
                out[k] = ax.to_display(v).tolist() if isinstance(v, list) else ax.to_display(v)
    return out


def marker_columns(result, var: str, units: DisplayUnits = DIMENSIONLESS) -> dict:
    """Columns of the marker source: one row per point and branch, in ``units`` (``w`` keeps
    the model frequency ω/ωn, ``rpm`` is the pinion speed in physical units)."""
    cols = {k: [] for k in ("frequency", "value", "fd_std", "fd_mean", "w", "rpm", "branch", "type", "label",
                            "status", "fill", "edge", "motion", "lyapunov")}
    if result is None:
        return cols
    # the branches' arrays end to end and names through lookup tables indexed by the codes (an
    # enum per point and a DataFrame cost ~15 ms a call, on the dashboard's event loop)
    dirs = result.directions
    cat = lambda name: np.concatenate([result.values(name, d) for d in dirs])  # noqa: E731
    codes = cat("impact").astype(int)
    names = _IMPACT_NAMES[codes]
    # a flagged point (not converged / diverged) is a hollow grey marker labelled by its flag, or
    # by its motion where its Lyapunov exponent settled (chaos stands out in a colour of its own)
    status = cat("status").astype(int)
    flags = np.full(codes.size, "not converged", dtype=object)
    for c, name in STATUS_NAMES.items():
        flags[status == c] = name
    edge = np.full(codes.size, FLAG_COLOR, dtype=object)
    ds = result.dataset
    if "motion" in ds:
        motion, lam = _MOTION_NAMES[cat("motion").astype(int)], cat("lyapunov")
        for m, (label, color) in MOTION_LABELS.items():
            flags[motion == m], edge[motion == m] = label, color
    else:  # a sweep file written before the exponents existed
        motion, lam = np.full(codes.size, "–", dtype=object), np.full(codes.size, np.nan)
    labels = np.where(status == 0, _IMPACT_LABELS[codes], flags)
    edge = np.where(status == 0, "white", edge)
    w = np.tile(result.frequency, len(dirs))
    cols = {"frequency": w, "value": cat(var), "fd_std": cat("fd_std"), "fd_mean": cat("fd_mean"), "w": w,
            "rpm": units.speed.to_display(w) if units.speed else np.full(w.size, np.nan),
            "branch": [d for d in dirs for _ in range(result.frequency.size)], "type": names.tolist(),
            "label": labels.tolist(),
            "status": flags.tolist(), "fill": np.where(status == 0, 1.0, 0.0), "edge": edge.tolist(),
            "motion": [m.replace("_", "-") for m in motion.tolist()], "lyapunov": lam}
    return _scaled(cols, units, x=("frequency",), y=("value", "fd_std", "fd_mean"))


def branch_columns(result, var: str, branch: str, units: DisplayUnits = DIMENSIONLESS) -> dict:
    if result is None or branch not in result.directions:
        return {"frequency": [], "value": []}
    return _scaled({"frequency": result.frequency, "value": result.values(var, branch)}, units,
                   x=("frequency",), y=("value",))


def marker_tooltips(units: DisplayUnits) -> list:
    """Hover of the sweep markers: the frequency (and pinion speed) and both values, in ``units``."""
    f, force = units.frequency, units.force
    speed = [(units.speed.short, f"@rpm{{{units.speed.fmt}}}"), ("ω/ωn", "@w{0.000}")] if units.speed else []
    return [(f.short, f"@frequency{{{f.fmt}}}"), *speed, ("branch", "@branch"),
            (units.fd_std.short, f"@fd_std{{{force.fmt}}}"), (units.fd_mean.short, f"@fd_mean{{{force.fmt}}}"),
            ("impact type", "@label"), ("status", "@status"), ("motion", "@motion"),
            ("λ max", "@lyapunov{0.00000}")]


def orbit_tooltips(units: DisplayUnits) -> tuple[list, list]:
    """Hovers of the periodic-orbit points and of the bifurcations (more digits: located)."""
    f, force = units.frequency, units.force
    values = [(units.fd_std.short, f"@fd_std{{{force.fmt}}}"), (units.fd_mean.short, f"@fd_mean{{{force.fmt}}}")]
    points = [(f.short, f"@w{{{f.fmt}00}}"), *values, ("orbit", "@stability, period @n_periods"),
              ("|μ| max", "@mu_max{0.0000}"), ("multipliers |μ|", "@multipliers"), ("impact type", "@impact")]
    bifs = [("bifurcation", "@label"), (f.short, f"@w{{{f.fmt}000}}"), *values,
            ("multipliers |μ|", "@multipliers"), ("period", "@n_periods")]
    return points, bifs


#: Periodic-orbit overlay: colour of the branches, and a marker per bifurcation type.
ORBIT_COLOR = "#c2185b"
BIFURCATION_STYLE = {"fold": ("diamond", "#ffd600", "fold (saddle-node, μ = +1)"),
                     "period_doubling": ("square", "#00e5ff", "period doubling (μ = −1)"),
                     "torus": ("hex", "#76ff03", "torus (complex pair |μ| = 1)")}
_EMPTY_LINES = {"xs": [], "ys": [], "branch": [], "n_periods": []}
_POINT_COLS = ("w", "value", "fd_std", "fd_mean", "stability", "mu_max", "multipliers", "impact", "n_periods")
_BIF_COLS = ("w", "value", "fd_std", "fd_mean", "type", "label", "multipliers", "n_periods")


def _multipliers_text(pairs) -> str:
    """'|μ| 1.0000, 0.4120 (real)' from [(re, im), ...]."""
    mods = [abs(complex(re, im)) for re, im in pairs]
    kind = "complex pair" if any(abs(im) > 1e-12 for _, im in pairs) else "real"
    return ", ".join(f"{m:.4f}" for m in mods) + f" ({kind})"


def orbit_columns(branches, var: str, units: DisplayUnits = DIMENSIONLESS) -> dict:
    """Columns of the periodic-orbit overlay of one spectrum from a
    :class:`hypoid.analysis.continuation.BranchSet` (or None: all empty).

    ``stable`` / ``unstable``: one polyline per run of equal stability (the ``segment`` of
    ``BranchSet.to_dataframe``), each extended to the first orbit of the next run of its branch
    so the solid and dashed parts join; ``points``: every orbit (for hover); ``bifurcations``:
    the located folds, period doublings and tori; frequencies and forces in ``units``."""
    out = {"stable": {k: [] for k in _EMPTY_LINES}, "unstable": {k: [] for k in _EMPTY_LINES},
           "points": {k: [] for k in _POINT_COLS}, "bifurcations": {k: [] for k in _BIF_COLS}}
    if branches is None:
        return out
    df = branches.to_dataframe()
    if len(df):
        for b, rows in df.groupby("branch", sort=True):
            rows = rows.sort_values("point")
            segs = [g for _, g in rows.groupby("segment", sort=True)]
            for i, g in enumerate(segs):
                w, v = g["w"].to_numpy(), g[var].to_numpy()
                if i + 1 < len(segs):
                    nxt = segs[i + 1].iloc[0]
                    w, v = np.r_[w, nxt["w"]], np.r_[v, nxt[var]]
                part = out["stable" if bool(g["stable"].iloc[0]) else "unstable"]
                part["xs"].append(w)
                part["ys"].append(v)
                part["branch"].append(int(b))
                part["n_periods"].append(int(g["n_periods"].iloc[0]))
        mu = [[(r.mu1_re, r.mu1_im), (r.mu2_re, r.mu2_im)] for r in df.itertuples()]
        out["points"] = {"w": df["w"].to_numpy(), "value": df[var].to_numpy(),
                         "fd_std": df["fd_std"].to_numpy(), "fd_mean": df["fd_mean"].to_numpy(),
                         "stability": np.where(df["stable"].to_numpy(), "stable", "unstable").tolist(),
                         "mu_max": df["mu_max"].to_numpy(), "multipliers": [_multipliers_text(m) for m in mu],
                         "impact": df["impact"].tolist(), "n_periods": df["n_periods"].to_numpy()}
    bifs = [b.to_dict() for b in branches.bifurcations]
    out["bifurcations"] = {"w": np.array([b["w"] for b in bifs], float),
                           "value": np.array([b[var] for b in bifs], float),
                           "fd_std": np.array([b["fd_std"] for b in bifs], float),
                           "fd_mean": np.array([b["fd_mean"] for b in bifs], float),
                           "type": [b["type"] for b in bifs],
                           "label": [BIFURCATION_STYLE[b["type"]][2] for b in bifs],
                           "multipliers": [_multipliers_text(b["multipliers"]) for b in bifs],
                           "n_periods": np.array([b["n_periods"] for b in bifs], int)}
    forces = ("value", "fd_std", "fd_mean")
    for part in ("stable", "unstable"):
        out[part] = _scaled(out[part], units, x=("xs",), y=("ys",))
    for part in ("points", "bifurcations"):
        out[part] = _scaled(out[part], units, x=("w",), y=forces)
    return out


def span_columns(jumps, units: DisplayUnits = DIMENSIONLESS) -> tuple[dict, dict]:
    spans = plots.hysteresis_spans(jumps)
    return (_scaled({"x0": [a for a, _ in spans], "x1": [b for _, b in spans]}, units, x=("x0", "x1")),
            _scaled({"x": plots.jump_positions(jumps)}, units, x=("x",)))


class SpectrumFigure:
    """One spectrum (``var`` = 'fd_std' or 'fd_mean'): branch lines, impact markers, Fs, jump
    and hysteresis shading, the selected point; ``update`` swaps the data in place.

    Everything is drawn in ``units`` (a :class:`hypoid.model.display.DisplayUnits`); :meth:`set_units`
    relabels and redraws the data last shown in other units, without recomputing anything."""

    def __init__(self, var: str, x_range=None, units: DisplayUnits = DIMENSIONLESS):
        self.var = var
        self.units = units
        self._owns_x_range = x_range is None  # a shared range is the owner's to rescale
        # what was last shown, in model units, so a change of units can redraw it
        self._shown = {"result": None, "jumps": None, "branches": None, "selected": (None, None)}
        self.figure = fig = figure(height=340, sizing_mode="stretch_width", x_range=x_range or DataRange1d(),
                                   y_range=DataRange1d(), tools="pan,xwheel_zoom,box_zoom,reset,save",
                                   name=f"spectrum-{var}", toolbar_location="above")
        fig.xaxis.name, fig.yaxis.name = f"xaxis-{var}", f"yaxis-{var}"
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
        labels = [plots.impact_label(t) for t in plots.IMPACTS] + ["unknown", "not converged", "diverged"] \
            + [lab for lab, _ in MOTION_LABELS.values()]
        colors = [plots.IMPACT_COLORS[t] for t in plots.IMPACTS] + [plots.IMPACT_COLORS[ImpactType.UNKNOWN]] \
            + [FLAG_COLOR] * 2 + [c for _, c in MOTION_LABELS.values()]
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
        self.legend = Legend(items=legend, label_text_font_size="8pt", spacing=0, click_policy="none")
        fig.add_layout(self.legend, "right")
        self.hover = HoverTool(renderers=[self.marker_renderer])
        fig.add_tools(self.hover)
        fig.add_tools(TapTool(renderers=[self.marker_renderer], behavior="inspect"))
        self._label()

    def _label(self) -> None:
        u = self.units
        self.figure.xaxis.axis_label = u.frequency.title
        self.figure.yaxis.axis_label = getattr(u, self.var).title
        self.hover.tooltips = marker_tooltips(u)
        if hasattr(self, "orbit_hovers"):
            for tool, tips in zip(self.orbit_hovers, orbit_tooltips(u)):
                tool.tooltips = tips

    def set_units(self, units: DisplayUnits) -> None:
        """Relabel the axes and hovers and redraw what is shown in ``units`` (data only); a zoomed
        or panned view keeps the same frequencies and values in view, in the new units."""
        old, self.units = self.units, units
        if self._owns_x_range:
            plots.rescale_range(self.figure.x_range, old.frequency, units.frequency)
        plots.rescale_range(self.figure.y_range, getattr(old, self.var), getattr(units, self.var))
        self._label()
        shown = self._shown
        self.update(shown["result"], shown["jumps"])
        if hasattr(self, "orbit_sources"):
            self.update_orbits(shown["branches"])
        self.select(*shown["selected"])

    # -- periodic-orbit overlay (the dashboard adds it; the offline report does not) ------------
    def add_orbit_layer(self) -> None:
        """Renderers for the periodic-orbit branches: stable runs solid, unstable dashed, the
        bifurcations as markers (one per type), hover on orbits and bifurcations.  Empty until
        :meth:`update_orbits`; their legend entries show only while there is data."""
        fig, var = self.figure, self.var
        self.orbit_sources = {s: ColumnDataSource({k: [] for k in _EMPTY_LINES}, name=f"orbits-{s}-{var}")
                              for s in ("stable", "unstable")}
        self.orbit_points = ColumnDataSource({k: [] for k in _POINT_COLS}, name=f"orbit-points-{var}")
        self.bifurcation_source = ColumnDataSource({k: [] for k in _BIF_COLS}, name=f"bifurcations-{var}")
        stable = fig.multi_line("xs", "ys", source=self.orbit_sources["stable"], line_color=ORBIT_COLOR,
                                line_width=2.5, line_alpha=0.85, line_dash="solid")
        unstable = fig.multi_line("xs", "ys", source=self.orbit_sources["unstable"], line_color=ORBIT_COLOR,
                                  line_width=2.5, line_alpha=0.85, line_dash="dashed")
        # hover targets on the orbits (transparent; the lines above are what is seen)
        points = fig.scatter("w", "value", source=self.orbit_points, size=6, fill_alpha=0, line_alpha=0,
                             hover_fill_color=ORBIT_COLOR, hover_fill_alpha=1.0, hover_line_alpha=0)
        types = list(BIFURCATION_STYLE)
        bifs = fig.scatter("w", "value", source=self.bifurcation_source, size=13, line_color="black",
                           line_width=1.2, marker=factor_mark("type", [BIFURCATION_STYLE[t][0] for t in types], types),
                           color=factor_cmap("type", [BIFURCATION_STYLE[t][1] for t in types], types))
        self.orbit_renderers = {"stable": stable, "unstable": unstable, "points": points, "bifurcations": bifs}
        self.orbit_legend = [LegendItem(label="periodic orbits: stable", renderers=[stable], visible=False),
                             LegendItem(label="periodic orbits: unstable", renderers=[unstable], visible=False),
                             LegendItem(label={"field": "label"}, renderers=[bifs], visible=False)]
        self.legend.items = list(self.legend.items) + self.orbit_legend
        self.orbit_hovers = (HoverTool(renderers=[points]), HoverTool(renderers=[bifs]))
        fig.add_tools(*self.orbit_hovers)
        self._label()

    def update_orbits(self, branches) -> None:
        """Show the branches of a :class:`hypoid.analysis.continuation.BranchSet` (None: clear)."""
        self._shown["branches"] = branches
        cols = orbit_columns(branches, self.var, self.units)
        for s, src in self.orbit_sources.items():
            src.data = cols[s]
        self.orbit_points.data = cols["points"]
        self.bifurcation_source.data = cols["bifurcations"]
        for item, n in zip(self.orbit_legend, (len(cols["stable"]["xs"]), len(cols["unstable"]["xs"]),
                                                len(cols["bifurcations"]["w"]))):
            item.visible = n > 0

    def update(self, result, jumps=None) -> None:
        """Show a new sweep (data only; the figure's models stay)."""
        u = self.units
        self._shown["result"] = result
        for d, src in self.lines.items():
            src.data = branch_columns(result, self.var, d, u)
        self.markers.data = marker_columns(result, self.var, u)
        self.fs.data = ({"frequency": [], "value": []} if result is None else _scaled(
            {"frequency": [result.frequency[0], result.frequency[-1]], "value": [result.fs] * 2}, u,
            x=("frequency",), y=("value",)))
        self.update_jumps(jumps)

    def update_jumps(self, jumps) -> None:
        self._shown["jumps"] = jumps
        self.strips.data, self.jump_lines.data = span_columns(jumps, self.units)

    def select(self, frequency: float | None, value: float | None) -> None:
        """Ring the point at model frequency ω/ωn ``frequency`` with model value ``value``."""
        self._shown["selected"] = (frequency, value)
        self.selected.data = ({"frequency": [], "value": []} if frequency is None else _scaled(
            {"frequency": [frequency], "value": [value]}, self.units, x=("frequency",), y=("value",)))

    def to_model(self, x: float, y: float) -> tuple[float, float]:
        """A position on the figure (display units) as model (ω/ωn, value): where a tap points."""
        return self.units.frequency.from_display(x), getattr(self.units, self.var).from_display(y)

    def plotted(self) -> dict:
        """What the figure shows, as numpy arrays (for tests and the benchmark)."""
        return {"lines": {d: {k: np.asarray(v) for k, v in s.data.items()} for d, s in self.lines.items()},
                "markers": {k: np.asarray(v) for k, v in self.markers.data.items()},
                "fs": self.fs.data["value"][0] if len(self.fs.data["value"]) else float("nan"), "hysteresis": dict(self.strips.data), "jumps": list(self.jump_lines.data["x"]),
                "selected": dict(self.selected.data),
                "orbits": self.plotted_orbits() if hasattr(self, "orbit_sources") else None}

    def plotted_orbits(self) -> dict:
        """The overlay's data: stable/unstable polylines (lists of arrays), orbit points and
        bifurcations (arrays)."""
        lines = {s: {"xs": [np.asarray(x) for x in src.data["xs"]], "ys": [np.asarray(y) for y in src.data["ys"]]}
                 for s, src in self.orbit_sources.items()}
        return {**lines, "points": {k: np.asarray(v) for k, v in self.orbit_points.data.items()},
                "bifurcations": {k: np.asarray(v) for k, v in self.bifurcation_source.data.items()},
                "legend": [i.visible for i in self.orbit_legend]}
