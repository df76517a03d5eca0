"""Fd STD and Fd mean against frequency, both branches, with a tap to pick a point."""
from __future__ import annotations

import numpy as np
import holoviews as hv
import panel as pn
import param
from panel.viewable import Viewer

from hypoid import ImpactType

from . import plots
from .compute import SweepRunner
from .parameters import PointSelection


def nearest_point(result, w: float, value: float, var: str) -> tuple[str, float]:
    """The sweep point nearest a tap at (``w``, ``value``) on the ``var`` plot: the nearest grid
    frequency, then the branch whose value there is closest (up on a tie)."""
    freqs = result.frequency
    i = int(np.argmin(np.abs(freqs - w)))
    best = min(result.directions,
               key=lambda d: abs(float(result.branch(d)[var].values[i]) - value))
    return best, float(freqs[i])


class SpectrumView(Viewer):
    """The two spectra (STD above, mean below, x axes linked), legend and a tap selection."""

    runner = param.ClassSelector(class_=SweepRunner)
    selection = param.ClassSelector(class_=PointSelection)

    def __init__(self, **kw):
        super().__init__(**kw)
        run, jumps = self.runner.param.run, self.runner.param.jumps
        sel = self.selection.param
        self.dmaps = {}
        self.taps = {}
        for var in plots.VARS:
            base = hv.DynamicMap(pn.bind(self._plot, run=run, jumps=jumps, var=var))
            marker = hv.DynamicMap(pn.bind(self._marker, run=run, branch=sel.branch, w=sel.w, var=var))
            # Overlay options go on the combined overlay: the product of two DynamicMaps does not
            # keep the options of its first operand
            self.dmaps[var] = (base * marker).opts(hv.opts.Overlay(**plots.spectrum_options(var)))
            tap = hv.streams.Tap(source=self.dmaps[var], x=None, y=None)
            tap.add_subscriber(lambda x, y, var=var: self.on_tap(x, y, var))
            self.taps[var] = tap
        # two panes, not an hv.Layout: responsive plots size properly on their own, and Panel
        # links the shared frequency axis across panes (linked_axes)
        self.panes = {var: pn.pane.HoloViews(d, sizing_mode="stretch_width", linked_axes=True,
                                             loading=self.runner.param.busy)
                      for var, d in self.dmaps.items()}
        self._legend = pn.pane.Markdown(self._legend_text(), sizing_mode="stretch_width",
                                        css_classes=["impact-legend"])
        self._layout = pn.Column(*self.panes.values(), self._legend, sizing_mode="stretch_width")

    @staticmethod
    def _plot(run, jumps, var):
        return plots.spectrum(None if run is None else run.result, jumps, var)

    @staticmethod
    def _marker(run, branch, w, var):
        """The selected point, drawn as a ring on top of the markers."""
        x, y = [], []
        if run is not None and branch in run.result.directions:
            pt = run.result.point(branch, w)
            x, y = [pt["frequency"]], [pt[var]]
        return hv.Points((x, y), [plots._W, hv.Dimension(var, label=plots.VARS[var])],
                         label="selected").opts(color=None, line_color="black", line_width=2, size=14,
                                                marker="circle")

    def on_tap(self, x, y, var: str) -> None:
        """Select the sweep point nearest a tap on the ``var`` plot (inspector follows)."""
        run = self.runner.run
        if run is None or x is None or y is None:
            return
        branch, w = nearest_point(run.result, float(x), float(y), var)
        self.selection.param.update(branch=branch, w=w)

    @staticmethod
    def _legend_text() -> str:
        rows = "\n".join(f"| <span style='color:{plots.IMPACT_COLORS[t]}'>●</span> **{t.name}** | {t.description} |"
                         for t in ImpactType if t.value)
        return ("Up sweep: solid line, ● markers; down sweep: dotted line, ▲ markers. Fs = (1 + η) Tp "
                "dashed (a jump is expected where STD exceeds it). Shaded: hysteresis (up ≠ down); "
                "dash-dot: located jumps. Click a point to inspect it.\n\n"
                "| type | meaning |\n|---|---|\n" + rows)

    def __panel__(self):
        return self._layout
