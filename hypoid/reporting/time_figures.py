"""The time-domain figures of one response as plain Bokeh, redrawn in place.

p(t) over the backlash zone, Fd(t) over its zero line, the phase plane (p, p′) over the
backlash zone, the Fd amplitude spectrum against harmonic order, and the Poincaré section
(stroboscopic points) between the lines p = ±b.  The dashboard's inspector, its gallery and the
offline case report all draw them with :class:`TimeFigure`.

Why not HoloViews ``DynamicMap`` panes (as before): each refresh of a HoloViews plot ends in a
re-scan of the whole served document's models (``doc.models.recompute``, ~930 models, 0.12-0.33 s
on this machine), four per inspector redraw, on the event loop and on the cores the page paints
with.  Replacing the data of an existing ``ColumnDataSource`` and the start/end of a ``Range1d``
changes no model references, so Bokeh does not re-scan (the same reason as
:mod:`hypoid.reporting.spectrum_figure`).

The ranges are fitted to the data at every redraw (as HoloViews' ``framewise`` did): a new point
or a units switch always shows its whole orbit, whatever the previous view was.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from bokeh.models import BoxAnnotation, ColumnDataSource, Range1d, Span
from bokeh.plotting import figure

from hypoid.model.display import DIMENSIONLESS, DisplayUnits

#: Harmonic orders shown by the spectrum (× mesh frequency).
MAX_ORDER = 6.0
ORDER_LABEL = "harmonic order (× mesh frequency)"
HEIGHT = 240
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
BAND = {"fill_color": "#90a4ae", "fill_alpha": 0.25, "line_alpha": 0}
LINE = {"line_color": "#555555", "line_dash": "dashed", "line_width": 1}


def history_columns(sim, units: DisplayUnits = DIMENSIONLESS) -> dict[str, np.ndarray]:
    """t, p, p′ and Fd of a simulation in ``units`` (empty arrays for None)."""
    if sim is None:
        return {k: np.zeros(0) for k in ("t", "p", "dp", "fd")}
    return {"t": units.time.to_display(sim.t), "p": units.displacement.to_display(sim.p),
            "dp": units.velocity.to_display(sim.dp), "fd": units.force.to_display(sim.fd)}


def spectrum_columns(sim, units: DisplayUnits = DIMENSIONLESS, max_order: float = MAX_ORDER):
    """Harmonic orders in (0, ``max_order``] and the one-sided Fd amplitudes there, in ``units``
    (sub-harmonics lie between the integers)."""
    if sim is None:
        return np.zeros(0), np.zeros(0)
    order, amp = sim.spectrum()
    keep = (order > 0) & (order <= max_order)
    return order[keep], units.amplitude.to_display(amp[keep])


def section_columns(points, units: DisplayUnits = DIMENSIONLESS):
    """Stroboscopic states ``(n, 2)`` (model units; None: none) as display p and p′."""
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, float).reshape(-1, 2)
    return units.displacement.to_display(pts[:, 0]), units.velocity.to_display(pts[:, 1])


@dataclass(frozen=True)
class _Kind:
    """How one figure draws: its axes (attributes of :class:`DisplayUnits`, or a fixed label),
    its data, its glyph and its guide."""

    x: str
    y: str
    columns: Callable  # (obj, units) -> (x values, y values)
    glyph: str  # "line", "spikes" or "scatter"
    color: str
    pad: tuple[float, float]  # fraction of the data's extent added on each side, per axis


def _history(x: str, y: str):
    """The columns function of a time-history kind: ``x`` and ``y`` of :func:`history_columns`."""
    def columns(sim, units):
        c = history_columns(sim, units)
        return c[x], c[y]
    return columns


KINDS = {
    "p": _Kind("time", "displacement", _history("t", "p"), "line", "#1f4e79", (0.0, 0.05)),
    "fd": _Kind("time", "force", _history("t", "fd"), "line", "#b71c1c", (0.0, 0.05)),
    "phase": _Kind("displacement", "velocity", _history("p", "dp"), "line", "#4a148c", (0.05, 0.05)),
    "spectrum": _Kind(ORDER_LABEL, "amplitude", spectrum_columns, "spikes", "#00695c", (0.0, 0.05)),
    "section": _Kind("displacement", "velocity", section_columns, "scatter", "#4a148c", (0.05, 0.05)),
}


def _fit(rng: Range1d, values: np.ndarray, pad: float, floor: float | None = None) -> None:
    """``rng`` over the finite ``values`` plus ``pad`` of their extent each side (below: from
    ``floor`` when given, unpadded); left as it is when there is nothing to fit."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return
    lo, hi = float(v.min()), float(v.max())
    if floor is not None:
        lo = min(lo, floor)
    span = hi - lo
    if span <= 0:  # one value (or a flat curve): a window around it
        span = max(abs(hi), 1.0) * 0.1
        lo, hi = lo - (0 if floor is not None else span), hi + span
    lo -= 0 if floor is not None else pad * span
    hi += pad * span
    rng.update(start=lo, end=hi, reset_start=lo, reset_end=hi)


#: The guides of each kind: the backlash band (p, phase plane), the zero line (Fd), the lines
#: p = ±b (section); placed by ``TimeFigure._place_guides``.
GUIDES = {"p": lambda: [BoxAnnotation(**BAND)], "phase": lambda: [BoxAnnotation(**BAND)],
          "fd": lambda: [Span(location=0, dimension="width", **LINE)],
          "section": lambda: [Span(dimension="height", **LINE), Span(dimension="height", **LINE)],
          "spectrum": list}


class TimeFigure:
    """One time-domain figure (``kind`` of :data:`KINDS`) in ``units``; :meth:`show` draws a
    simulation (the section: its points) into the same models.

    ``figure`` is the Bokeh figure; ``source`` holds the drawn ``x``/``y``; ``guides`` are the
    backlash band or lines, or the zero line."""

    def __init__(self, kind: str, units: DisplayUnits = DIMENSIONLESS, title: str = "", height: int = HEIGHT):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.kind, self.spec, self.units = kind, KINDS[kind], units
        self.figure = figure(title=title, height=height, sizing_mode="stretch_width", tools=TOOLS,
                             x_range=Range1d(0, 1), y_range=Range1d(0, 1), output_backend="canvas",
                             name=f"time-{kind}")
        self.figure.grid.grid_line_alpha = 0.6
        self.source = ColumnDataSource({"x": np.zeros(0), "y": np.zeros(0)})
        spec, f = self.spec, self.figure
        if spec.glyph == "line":
            f.line("x", "y", source=self.source, line_color=spec.color, line_width=1.2)
        elif spec.glyph == "spikes":
            f.segment(x0="x", y0=0, x1="x", y1="y", source=self.source, line_color=spec.color, line_width=2)
        else:
            f.scatter("x", "y", source=self.source, color=spec.color, size=4)
        self.guides = GUIDES[kind]()
        for g in self.guides:
            f.add_layout(g)
        if kind == "spectrum":
            f.x_range.update(start=0, end=MAX_ORDER, reset_start=0, reset_end=MAX_ORDER)
        self._shown = None
        self._place_guides()
        self._label()

    def _axis_title(self, name: str) -> str:
        return getattr(self.units, name).title if hasattr(self.units, name) else name

    def _label(self) -> None:
        self.figure.xaxis.axis_label = self._axis_title(self.spec.x)
        self.figure.yaxis.axis_label = self._axis_title(self.spec.y)

    def _place_guides(self) -> None:
        b = self.units.displacement.scale  # the half backlash b in the units shown
        if self.kind == "p":
            self.guides[0].update(bottom=-b, top=b)
        elif self.kind == "phase":
            self.guides[0].update(left=-b, right=b)
        elif self.kind == "section":
            self.guides[0].location, self.guides[1].location = -b, b

    def show(self, obj, units: DisplayUnits | None = None) -> "TimeFigure":
        """Draw ``obj`` (a :class:`hypoid.Simulation`; for ``"section"`` an ``(n, 2)`` array of
        stroboscopic states; None: empty) in ``units`` (default: the current ones)."""
        if units is not None and units is not self.units:
            self.units = units
            self._label()
            self._place_guides()
        self._shown = obj
        x, y = self.spec.columns(obj, self.units)
        self.source.data = {"x": x, "y": y}
        if self.kind != "spectrum":
            _fit(self.figure.x_range, x, self.spec.pad[0])
        _fit(self.figure.y_range, y, self.spec.pad[1], floor=0.0 if self.kind == "spectrum" else None)
        return self

    def set_units(self, units: DisplayUnits) -> None:
        """Redraw what is shown in ``units`` (labels, guides, data and ranges)."""
        self.show(self._shown, units)


#: The titles :func:`history_figures` gives each kind (after its prefix).
TITLES = {"p": "p(t)", "fd": "Fd(t)", "phase": "phase plane", "spectrum": "Fd spectrum", "section": "Poincaré section"}


def history_figures(sim, prefix: str = "", units: DisplayUnits = DIMENSIONLESS,
                    kinds: tuple[str, ...] = ("p", "fd", "phase"), height: int = HEIGHT) -> list:
    """Bokeh figures of a simulation, one per kind, each titled ``prefix`` + its name."""
    return [TimeFigure(k, units, title=f"{prefix}{TITLES[k]}", height=height).show(sim).figure for k in kinds]


__all__ = ["KINDS", "MAX_ORDER", "ORDER_LABEL", "TimeFigure", "history_columns", "history_figures",
           "section_columns", "spectrum_columns"]
