"""The inspector: the steady time history of one sweep point, its orbit and its spectrum."""
from __future__ import annotations

import panel as pn
import param

import hypoid
from hypoid.model.display import DIMENSIONLESS, DisplayUnits

from hypoid.reporting.time_figures import TimeFigure
from .basins_view import BasinsView
from .branches import BranchRunner
from .compute import CACHE_ITEMS
from .document import behind_redraws, combined, on_document
from .parameters import PointSelection
from .text import markdown_literal
from .views import SweepView

PERIODS = 8
#: Stroboscopic points of the Poincaré section computed on request.
SECTION_POINTS = 300


def _simulate(key: tuple, result: hypoid.SweepResult, case: hypoid.LoadCase, branch: str,
              w: float) -> hypoid.Simulation:
    """The steady orbit of a sweep point (``case``: the result's): start from the point's recorded
    end state, so the time history is exactly that branch's response (not whichever orbit a cold
    start finds)."""
    pt = result.point(branch, w)
    return hypoid.simulate(case, pt["frequency"], x0=(pt["end_p"], pt["end_v"]), periods=PERIODS,
                           settings=result.settings)


#: Memoised on (sweep key, branch, frequency); the result and its case are not part of the key.
cached_simulation = pn.cache(_simulate, max_items=4 * CACHE_ITEMS, policy="LRU",
                             hash_funcs={hypoid.SweepResult: lambda _: b"result", hypoid.LoadCase: lambda _: b"case"})


def point_simulation(run, branch: str, w: float) -> hypoid.Simulation:
    return cached_simulation(run.key, run.result, run.case, branch, float(run.result.point(branch, w)["frequency"]))


def describe(sim: hypoid.Simulation, branch: str, units: DisplayUnits = DIMENSIONLESS) -> str:
    """Markdown: the impact type named and explained, and the point's numbers (in ``units``)."""
    t = sim.impact
    s = sim.stats
    period = f"period-{sim.period}" if sim.period > 0 else "not periodic within the detection limit"
    p, force = units.displacement, units.force_text
    return (f"### {t.name} — {t.family}\n{t.description}\n\n"
            f"**{units.frequency_text(sim.w)}** on the **{branch}** sweep · Fd STD {force(s['fd_std'])}, "
            f"mean {force(s['fd_mean'])} (Fs {force(sim.case.fs)}) · p from {p.text(s['p_min'])} to "
            f"{p.text(s['p_max'])} ({p.unit}) · {period}")


def _flag(run, branch: str, w: float) -> str:
    """A warning line for a flagged sweep point ('' for an ok one)."""
    if branch not in run.result.directions:
        return ""
    pt = run.result.point(branch, w)
    status = int(pt.get("status", 0))
    if status == 2:
        return (f"**diverged** at ω/ωn = {pt['frequency']:.3f} on the {branch} sweep — the state left the "
                "sane bound, no value is shown; the sweep went on from the static state.")
    if status:
        return (f"**not converged** — no steady state within {run.result.settings.max_periods} periods at "
                f"ω/ωn = {pt['frequency']:.3f}; the numbers below are not a steady response.\n\n")
    return ""


class InspectorView(SweepView):
    """Time histories of p (backlash band) and Fd (zero line), phase plane, Fd spectrum."""

    selection = param.ClassSelector(class_=PointSelection)
    sim = param.Parameter(default=None, doc="hypoid.Simulation of the selected point")
    section = param.Parameter(default=None, doc="Poincaré section of the selected point ((n, 2) p, p'), on request")
    message = param.String(default="")
    defer = param.Callable(default=None, doc="""
        Served: how the redraw for a new run is started on the document's event loop,
        ``defer(fn)`` (the dashboard's waits for the page's paint of the new spectra); None: at once.""")
    orbits = param.ClassSelector(class_=BranchRunner, default=None,
                                 doc="The orbit overlay: with it, a basins view where it shows coexisting responses")

    def __init__(self, **kw):
        super().__init__(**kw)
        self.w_input = pn.widgets.FloatInput.from_param(self.selection.param.w, step=0.01, width=130)
        self.branch_input = pn.widgets.RadioButtonGroup.from_param(self.selection.param.branch, width=140)
        self.text = pn.pane.Markdown("", sizing_mode="stretch_width", css_classes=["inspector-text"])
        units = self.display.current
        # plain Bokeh figures redrawn through their data sources (hypoid.reporting.time_figures:
        # a HoloViews refresh re-scanned the whole served document, four times per redraw)
        self.figures = {k: TimeFigure(k, units) for k in ("p", "fd", "phase", "spectrum")}
        self.panes = [pn.pane.Bokeh(f.figure, sizing_mode="stretch_width") for f in self.figures.values()]
        grid = pn.GridBox(*self.panes, ncols=2, sizing_mode="stretch_width")
        # the Poincaré section: computed on request (a few hundred periods), beside the phase plane
        self.section_button = pn.widgets.Button(label=f"Poincaré section ({SECTION_POINTS} periods)",
                                                width=240, css_classes=["poincare-button"])
        self.section_button.on_click(lambda e: self.compute_section())
        self.section_figure = TimeFigure("section", units, title="Poincaré section (t = kT)")
        self.section_figure.figure.css_classes = ["poincare-section"]  # a Bokeh pane does not pass its own on
        self.section_pane = pn.pane.Bokeh(self.section_figure.figure, sizing_mode="stretch_width")
        self.panes.append(self.section_pane)
        # the basins of attraction, where the orbit overlay has more than one stable orbit
        self.basins = (BasinsView(runner=self.runner, selection=self.selection, display=self.display,
                                  orbits=self.orbits) if self.orbits is not None else None)
        tools = [self.section_button] + ([self.basins.button] if self.basins is not None else [])
        self._layout = pn.Column(
            pn.Row(pn.pane.Markdown("**Inspect a point** (click a spectrum, or pick):", margin=(12, 5)),
                   self.w_input, self.branch_input, *tools),
            self.text, grid, self.section_pane, *([self.basins] if self.basins is not None else []),
            sizing_mode="stretch_width")
        self.selection.param.watch(self._update, ["branch", "w"])
        self.runner.param.watch(self._on_run, ["run"])
        self.display.param.watch(self._update, ["current"])
        self.param.watch(lambda e: self._apply(self._draw), ["sim"])
        self.param.watch(lambda e: self._apply(self._draw_section), ["section"])
        self.display.param.watch(lambda e: self._apply(self._draw_all), ["current"])
        self._update()
        self._draw_all()

    # -- drawing (data only: the figures' models stay) -------------------------------------------
    def _apply(self, fn) -> None:
        """``fn`` where editing the figures is safe, as one patch message; in a notebook the
        edits are pushed over the comm (see :class:`SpectrumView`)."""
        def edit():
            with combined(self.figures["p"].figure):
                fn()
        on_document(self.figures["p"].figure, edit)
        pn.io.push_notebook(*self.panes)

    def _draw(self) -> None:
        """The selected point's orbit (as it is when the edit runs: the latest wins)."""
        units = self.display.current
        for f in self.figures.values():
            f.show(self.sim, units)

    def _draw_section(self) -> None:
        self.section_figure.show(self.section, self.display.current)

    def _draw_all(self) -> None:
        self._draw()
        self._draw_section()

    def _on_run(self, *events) -> None:
        """A new sweep: redraw the selected point after the spectra.

        On a server the run lands on a worker thread; the update is queued on the document's
        event loop behind the spectra's redraw and handed to ``defer`` there (the dashboard's
        waits for the page's paint of the new spectra: the time history is simulated on the loop,
        and its figures' patch would reach the page while it paints)."""
        behind_redraws(lambda: self._update() if self.defer is None else self.defer(self._update))

    def _update(self, *events) -> None:
        run = self.runner.run
        if run is None:
            return
        branch, w = self.selection.branch, self.selection.w
        flag = _flag(run, branch, w)
        if flag.startswith("**diverged"):  # no finite state to start a time history from
            self.text.object, self.sim = flag, None
            return
        try:
            sim = point_simulation(run, branch, w)
        except hypoid.ValidationError as err:
            self.text.object = f"**No time history at this point** — {markdown_literal(err)}"
            self.sim = None
            return
        except Exception as err:  # a message in the page, never a traceback
            self.text.object = f"**The time history failed** — {markdown_literal(f'{type(err).__name__}: {err}')}"
            self.sim = None
            return
        self.text.object = flag + describe(sim, branch, self.display.current)
        if sim is not self.sim:  # (the same orbit in new units is redrawn by the units watcher)
            self.sim = sim
        self.section = None  # a new point: its section is computed on request

    def compute_section(self) -> None:
        """The selected point's stroboscopic states over :data:`SECTION_POINTS` periods from its
        end state (the engine's samples)."""
        run = self.runner.run
        if run is None or self.selection.branch not in run.result.directions:
            return
        pt = run.result.point(self.selection.branch, self.selection.w)
        if int(pt.get("status", 0)) == 2:
            self.section = None
            return
        self.section = hypoid.poincare_section(run.case, pt["frequency"], x0=(pt["end_p"], pt["end_v"]),
                                               points=SECTION_POINTS, settings=run.result.settings)

    def __panel__(self):
        return self._layout
