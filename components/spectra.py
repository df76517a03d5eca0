"""Fd STD and Fd mean against frequency, both branches, with a tap to pick a point."""
from __future__ import annotations

import numpy as np
import panel as pn
import param
from bokeh import events

from hypoid import ImpactType

from hypoid.reporting import plots
from .branches import BranchRunner
from .document import combined, on_document
from .lifecycle import session_document
from .paint import PaintReport
from .parameters import PointSelection
from hypoid.reporting.spectrum_figure import SpectrumFigure
from .text import literal
from .views import SweepView


def nearest_point(result, w: float, value: float, var: str) -> tuple[str, float]:
    """The sweep point nearest a tap at (``w``, ``value``) on the ``var`` plot: the nearest grid
    frequency, then the branch whose value there is closest (up on a tie)."""
    freqs = result.frequency
    i = int(np.argmin(np.abs(freqs - w)))
    best = min(result.directions,
               key=lambda d: abs(float(result.branch(d)[var].values[i]) - value))
    return best, float(freqs[i])


class SpectrumView(SweepView):
    """The two spectra (STD above, mean below, frequency axes shared), legend text, tap selection,
    and on request the periodic-orbit branches overlaid (``orbits``, a :class:`BranchRunner`), in
    the units of ``display`` (switching redraws the data held, it runs nothing)."""

    selection = param.ClassSelector(class_=PointSelection)
    orbits = param.ClassSelector(class_=BranchRunner, doc="Branches of the overlay (toggle: ``orbits.enabled``)")

    def __init__(self, **kw):
        super().__init__(**kw)
        if self.orbits is None:
            self.orbits = BranchRunner(runner=self.runner)
        units = self.display.current
        std = SpectrumFigure("fd_std", units=units)
        mean = SpectrumFigure("fd_mean", x_range=std.figure.x_range, units=units)  # one shared frequency axis
        self.figures = {"fd_std": std, "fd_mean": mean}
        for f in self.figures.values():
            f.add_orbit_layer()
        for var, f in self.figures.items():
            f.figure.on_event(events.Tap, lambda e, var=var: self.on_tap(e.x, e.y, var))
        self.panes = {var: pn.pane.Bokeh(f.figure, sizing_mode="stretch_width") for var, f in self.figures.items()}
        self._legend = pn.pane.Markdown(self._legend_text(), sizing_mode="stretch_width",
                                        css_classes=["impact-legend"])
        self.orbits_toggle = pn.widgets.Toggle.from_param(self.orbits.param.enabled, color="default",
                                                          width=330, css_classes=["orbits-toggle"])
        # the status changes text only (no visibility toggling: that re-lays out the page)
        self.orbits_status = pn.pane.Markdown(literal(self.orbits.param.status), sizing_mode="stretch_width",
                                              css_classes=["orbits-status"], margin=(12, 10, 0, 10))
        self._layout = pn.Column(pn.Row(self.orbits_toggle, self.orbits_status, sizing_mode="stretch_width"),
                                 *self.panes.values(), self._legend, sizing_mode="stretch_width")
        self._draw_run()
        # served: the page reports when it has painted a new run (what follows a sweep waits for it)
        self.paint = PaintReport(self.figures["fd_mean"].markers, served=session_document() is not None)
        self.orbits.param.watch(self._on_orbits, ["branches"])
        self.runner.param.watch(self._on_run, ["run"])
        self.runner.param.watch(self._on_jumps, ["jumps"])
        self.selection.param.watch(self._on_select, ["branch", "w"])
        self.display.param.watch(self._on_units, ["current"])

    # -- updates (data only) -------------------------------------------------------------------
    def _draw_run(self) -> None:
        run, jumps = self.runner.run, self.runner.jumps
        result = None if run is None else run.result

        def draw(var, f):
            f.update(result, jumps)
            self._select(var, f)

        self._each_figure(draw)

    def _select(self, var: str, f: SpectrumFigure) -> None:
        run = self.runner.run
        if run is None or self.selection.branch not in run.result.directions:
            f.select(None, None)
        else:
            pt = run.result.point(self.selection.branch, self.selection.w)
            f.select(pt["frequency"], pt[var])

    def _draw_selection(self) -> None:
        self._each_figure(self._select)

    def _apply(self, fn) -> None:
        on_document(self.figures["fd_std"].figure, fn)
        self._push_notebook()

    def _push_notebook(self) -> None:
        """In a notebook the figures' document changes travel only when pushed over the comm
        (Panel does it after updating a model of its own; a Bokeh pane's figure edited in place
        needs Panel's public ``push_notebook``).  A no-op when served or not displayed."""
        pn.io.push_notebook(*self.panes.values())

    def _on_run(self, *events) -> None:
        def draw():
            self._draw_run()
            self.paint.drawn()

        self._apply(draw)

    def after_paint(self, fn) -> None:
        """Call ``fn()`` once the page has painted the latest run (served; elsewhere now); call
        on the document's event loop.  See ``components/paint.py``."""
        self.paint.after_paint(fn)

    def _on_jumps(self, *events) -> None:
        jumps = self.runner.jumps
        self._apply(lambda: [f.update_jumps(jumps) for f in self.figures.values()])

    def _each_figure(self, fn) -> None:
        """``fn(var, figure)`` for both spectra, as one patch message (one repaint in the browser)."""
        with combined(self.figures["fd_std"].figure):
            for var, f in self.figures.items():
                fn(var, f)

    def _draw_orbits(self) -> None:
        branches = self.orbits.branches
        self._each_figure(lambda var, f: f.update_orbits(branches))

    def _on_units(self, *events) -> None:
        units = self.display.current
        self._apply(lambda: self._each_figure(lambda var, f: f.set_units(units)))

    def _on_orbits(self, *events) -> None:
        self._apply(self._draw_orbits)

    def _on_select(self, *events) -> None:
        self._apply(self._draw_selection)

    def on_tap(self, x, y, var: str) -> None:
        """Select the sweep point nearest a tap at (``x``, ``y``), in the axes' units, on the
        ``var`` plot (inspector follows)."""
        run = self.runner.run
        if run is None or x is None or y is None:
            return
        w, value = self.figures[var].to_model(float(x), float(y))
        branch, w = nearest_point(run.result, w, value, var)
        self.selection.param.update(branch=branch, w=w)

    def plotted(self, var: str) -> dict:
        return self.figures[var].plotted()

    @staticmethod
    def _legend_text() -> str:
        rows = "\n".join(f"| <span style='color:{plots.IMPACT_COLORS[t]}'>●</span> **{t.name}** | {t.description} |"
                         for t in ImpactType if t.value)
        return ("Up sweep: solid line, ● markers; down sweep: dotted line, ▲ markers. Fs = (1 + η) Tp "
                "dashed (a jump is expected where STD exceeds it). Shaded: hysteresis (up ≠ down); "
                "dash-dot: located jumps. Click a point to inspect it. Periodic orbits (on request): "
                "stable solid, unstable dashed; ◆ fold, ■ period doubling, ⬢ torus.\n\n"
                "| type | meaning |\n|---|---|\n" + rows)

    def __panel__(self):
        return self._layout
