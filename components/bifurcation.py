"""The bifurcation diagram tab: every sweep point's stroboscopic samples against frequency."""
from __future__ import annotations

import panel as pn
import param

from hypoid.reporting.bifurcation_figure import BifurcationFigure

from .document import on_document
from .views import SweepView

EXPLAIN = ("Each sweep point's state p at t = kT over the last periods of its steady window (up: ● blue, "
           "down: ▲ orange). A period-m response shows m dots; hollow markers are points that are not "
           "periodic (magenta: chaotic, λ > 0; purple: quasi-periodic; grey: not converged). "
           "Hover a dot for the point's motion, period and largest Lyapunov exponent λ.")


class BifurcationView(SweepView):
    """The diagram of ``runner``'s current sweep in ``display``'s units (data swapped in place)."""

    shown = param.Boolean(default=True, doc="The diagram is on screen: redrawn with every sweep; while "
                                            "hidden (another tab) drawn only when shown again")

    def __init__(self, **kw):
        super().__init__(**kw)
        self._drawn = None  # the run the figure shows
        self.figure = BifurcationFigure(units=self.display.current)
        self.pane = pn.pane.Bokeh(self.figure.figure, sizing_mode="stretch_width")
        self._layout = pn.Column(pn.pane.Markdown(EXPLAIN, sizing_mode="stretch_width"), self.pane,
                                 sizing_mode="stretch_width", css_classes=["bifurcation-view"])
        self._draw()
        self.runner.param.watch(self._refresh, ["run"])
        self.param.watch(self._refresh, ["shown"])
        self.display.param.watch(lambda *e: self._apply(lambda: self.figure.set_units(self.display.current)),
                                 ["current"])

    def _refresh(self, *events) -> None:
        # a slider step pays for the visible views only (~15 ms of columns per sweep here)
        if self.shown and self._drawn is not self.runner.run:
            self._apply(self._draw)

    def _draw(self) -> None:
        run = self._drawn = self.runner.run
        self.figure.update(None if run is None else run.result)

    def _apply(self, fn) -> None:
        on_document(self.figure.figure, fn)
        pn.io.push_notebook(self.pane)

    def plotted(self) -> dict:
        return self.figure.plotted()

    def __panel__(self):
        return self._layout
