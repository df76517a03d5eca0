"""The basins of attraction at the inspected point, opened from the inspector.

Where the periodic-orbit overlay (:class:`components.branches.BranchRunner`) has more than one
stable orbit at the inspected frequency, the inspector shows a *Basins of attraction* button.
It computes :func:`hypoid.analysis.basins.basins` on a :data:`GRID` x :data:`GRID` grid of start
states at phase 0: the attractors are the overlay's stable orbits and the sweeps' steady states
there, polished at that frequency (no new continuation), the cells run on the local cores in
Panel's thread pool, with progress.  Every request takes a ticket (latest wins): a new sweep, a
new inspected point or a changed overlay outdates the computation in flight, which stops at its
next cell, and clears the image.  The image is coloured per attractor, with the attractors'
stroboscopic points marked and a legend of the shares, in the dashboard's display units.
"""
from __future__ import annotations

import time

import panel as pn
import param

import hypoid
from hypoid.analysis.basins import ROWS_PER_CELL, basins, find_attractors, stable_guesses
from hypoid.reporting.basins_figure import BasinsFigure

from .branches import MAX_PERIOD, BranchRunner, branch_key
from .latest import Abandoned, LatestWins, page_outcome
from .parameters import PointSelection
from .document import on_document
from .text import markdown_literal
from .views import SweepView

#: Start states per axis of the dashboard's basins (a 200-grid is the CLI's).
GRID = 80

EXPLAIN = ("Each pixel is a start state (p0, p0′) at phase 0 of the mesh period, coloured by the stable "
           "response it settles on (grey: none of them within the period budget). The markers are the "
           "attractors' stroboscopic points.")


class BasinsView(SweepView):
    """The basins at the inspected (case, w), on request, while the overlay shows coexistence."""

    selection = param.ClassSelector(class_=PointSelection)
    orbits = param.ClassSelector(class_=BranchRunner, doc="The orbit overlay whose stable orbits are the attractors")
    result = param.Parameter(default=None, doc="The basins dataset shown (None: none)")
    busy = param.Boolean(default=False)
    done_cells = param.Integer(default=0)
    total_cells = param.Integer(default=1)
    status = param.String(default="")

    def __init__(self, **kw):
        super().__init__(**kw)
        self.requests = LatestWins(session_of=self.runner.requests)
        self.figure = BasinsFigure(units=self.display.current)
        self.button = pn.widgets.Button(label=f"Basins of attraction ({GRID} × {GRID})", width=230,
                                        visible=False, css_classes=["basins-button"])
        self.button.on_click(lambda e: self.request())
        self.progress = pn.indicators.Progress(value=self.param.done_cells, max=self.param.total_cells,
                                               width=200, bar_color="primary", margin=(8, 10))
        self.status_pane = pn.pane.Markdown(self.param.status, sizing_mode="stretch_width",
                                            css_classes=["basins-status"])
        self.pane = pn.pane.Bokeh(self.figure.figure, sizing_mode="stretch_width")
        self._layout = pn.Column(pn.pane.Markdown(EXPLAIN, sizing_mode="stretch_width"),
                                 pn.Row(self.progress, self.status_pane, sizing_mode="stretch_width"),
                                 self.pane, visible=False, sizing_mode="stretch_width",
                                 css_classes=["basins-view"])
        self.selection.param.watch(self._invalidate, ["branch", "w"])
        self.runner.param.watch(self._invalidate, ["run"])
        self.orbits.param.watch(self._invalidate, ["branches"])
        self.display.param.watch(lambda *e: self._draw(), ["current"])
        self._refresh_button()

    # -- what is inspected ------------------------------------------------------------------
    def _frequency(self) -> float | None:
        run = self.runner.run
        if run is None:
            return None
        try:
            return float(run.result.point(self.selection.branch, self.selection.w)["frequency"])
        except (KeyError, ValueError, IndexError, hypoid.ValidationError):
            return None

    def _branches(self):
        """The overlay's branches if they belong to the current sweep's case and range."""
        run, bs = self.runner.run, self.orbits.branches
        if run is None or bs is None or self.orbits.key != branch_key(run.key):
            return None
        return bs

    def stable_responses(self) -> int:
        """Stable orbits of the overlay at the inspected frequency."""
        bs, w = self._branches(), self._frequency()
        return 0 if bs is None or w is None else len(stable_guesses(bs, w))

    def _refresh_button(self) -> None:
        n = self.stable_responses()
        self.button.visible = n > 1
        self.button.disabled = self.busy

    # -- requests -----------------------------------------------------------------------------
    def _invalidate(self, *events) -> None:
        """Parameters changed: outdate the computation in flight and drop the image (a view
        already hidden and empty is left alone: toggling visibility re-lays out the page)."""
        self.requests.issue()
        shown = self.result is not None or self._layout.visible
        with self.requests.lock:
            self.param.update(result=None, busy=False, done_cells=0, status="")
        if shown:
            self._layout.visible = False
            self._draw()
        self._refresh_button()

    def request(self, threaded: bool | None = None) -> None:
        """Compute the basins at the inspected point (in the thread pool when served)."""
        bs, w, run = self._branches(), self._frequency(), self.runner.run
        if bs is None or w is None or run is None:
            return
        ticket = self.requests.issue()
        cells = -(-GRID // ROWS_PER_CELL)
        with self.requests.lock:
            self.param.update(result=None, busy=True, done_cells=0, total_cells=cells,
                              status=f"Finding the attractors at ω/ωn = {w:.4g}…")
        self._layout.visible = True
        self.button.disabled = True
        self._draw()
        case = run.case
        self.requests.start(lambda: self._execute(case, w, bs, ticket), threaded)

    def _progress(self, ticket: int):
        def step(n: int = 1) -> None:
            if not self.requests.current(ticket):
                raise Abandoned
            with self.requests.applying(ticket) as current:
                if current:
                    self.done_cells = min(self.done_cells + n, self.total_cells)
                    self.status = f"Computing basins… (cell {self.done_cells} of {self.total_cells})"
        return step

    def _execute(self, case, w: float, bs, ticket: int) -> None:
        t0 = time.perf_counter()
        try:
            ds, error = page_outcome(lambda: self._compute(case, w, bs, ticket), "basins", "basin computation",
                                     markdown_literal)
        except Abandoned:
            return
        if isinstance(ds, str):  # fewer than two attractors: nothing to compute
            ds, error = None, ds
        seconds = time.perf_counter() - t0
        with self.requests.applying(ticket) as current:
            if not current:
                return
            if ds is None:
                self.param.update(busy=False, status=error)
            else:
                shares = ", ".join(f"{100 * float(f):.1f} %" for f in ds["fraction"].values)
                self.param.update(result=ds, busy=False, done_cells=self.total_cells,
                                  status=f"{ds.sizes['attractor']} attractors at ω/ωn = {w:.4g} (shares {shares}) "
                                         f"· {GRID} × {GRID} start states · {seconds:.1f} s")
        self.button.disabled = False
        self._draw()

    def _compute(self, case, w: float, bs, ticket: int):
        """The basins dataset, or why there are none (str)."""
        atts = find_attractors(case, w, branches=bs, max_period=MAX_PERIOD)
        if not self.requests.current(ticket):
            raise Abandoned
        if len(atts) < 2:
            return f"Only {len(atts)} stable response at ω/ωn = {w:.4g} after polishing: no basins to show."
        with self.requests.applying(ticket) as current:
            if current:
                self.status = f"Computing basins… ({len(atts)} attractors)"
        return basins(case, w, grid=GRID, attractors=atts, progress=self._progress(ticket))

    # -- drawing ------------------------------------------------------------------------------
    def _draw(self) -> None:
        units, ds = self.display.current, self.result

        on_document(self.figure.figure, lambda: self.figure.show(ds, units))
        pn.io.push_notebook(self.pane)

    def plotted(self) -> dict:
        return self.figure.plotted()

    def __panel__(self):
        return self._layout
