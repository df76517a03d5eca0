"""One representative time history and phase plane per impact type (the paper's Figs 8 and 9)."""
from __future__ import annotations

import panel as pn

import hypoid
from hypoid import ImpactType
from hypoid.model.display import DIMENSIONLESS

from hypoid.reporting.time_figures import history_figures
from hypoid.reporting.gallery import representatives

from .inspector import point_simulation
from .views import SweepView


class GalleryView(SweepView):
    """A row per impact type of the current sweep: p(t) with the backlash band, and p–p′."""


    def __init__(self, **kw):
        super().__init__(**kw)
        # lazy: rebuilt only when its tab is shown, so it never delays the spectra; a change of
        # units rebuilds it from the cached time histories
        self._content = pn.panel(pn.bind(self.build, self.runner.param.run, self.display.param.current), lazy=True,
                                 sizing_mode="stretch_width")

    def items(self, run) -> list[tuple[ImpactType, str, hypoid.Simulation]]:
        """(type, branch, simulation) for every impact type in ``run``."""
        if run is None:
            return []
        out = []
        for t, (branch, w) in representatives(run.result).items():
            out.append((t, branch, point_simulation(run, branch, w)))
        return out

    def build(self, run, units=DIMENSIONLESS):
        items = self.items(run)
        if not items:
            return pn.pane.Markdown("No sweep yet.")
        rows = [pn.pane.Markdown("Each impact type found in the current sweep, at the middle of its "
                                 "longest stretch of frequencies (as the paper's Figures 8 and 9).")]
        for t, branch, sim in items:
            title = f"{t.name} — {units.frequency_text(sim.w)}, {branch} sweep"
            rows.append(pn.pane.Markdown(f"**{title}**: {t.description}", margin=(10, 5, 0, 5)))
            # each figure has its own ranges (the examples differ by an order of magnitude)
            rows.append(pn.Row(*[pn.pane.Bokeh(f, sizing_mode="stretch_width")
                                 for f in history_figures(sim, f"{title}: ", units=units, kinds=("p", "phase"))],
                               sizing_mode="stretch_width"))
        return pn.Column(*rows, sizing_mode="stretch_width")

    def __panel__(self):
        return self._content
