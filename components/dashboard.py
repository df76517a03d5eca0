"""The dashboard: controls, verdict, spectra, inspector and gallery around one sweep runner.

``Dashboard()`` displays as is in a notebook cell (``__panel__`` is a plain layout);
``Dashboard().servable()`` puts the same components in a BootstrapTemplate (its design
loads no web fonts, so the page makes no external requests) with the project's
logo and styles (``assets/``) and syncs the parameters with the URL.
"""
from __future__ import annotations

from pathlib import Path

import panel as pn
import param
from panel.viewable import Viewer

from .compute import SweepRunner
from .controls import Controls
from .downloads import DownloadsView
from .bifurcation import BifurcationView
from .gallery import GalleryView
from .inspector import InspectorView
from .lifecycle import SessionBusyIndicator, release_links, serialize_busy_count, serve_resources_locally, track
from .map_runner import MapRunner
from .map_view import MapState, OperatingMapView
from .notebook import extension as notebook_extension
from .parameters import HARMONIC_PARAMS, PointSelection, SweepParameters
from .spectra import SpectrumView
from .text import literal, markdown_literal, quoted
from .units_controls import DisplaySettings, UnitsControls
from .url import UrlState
from .verdict import VerdictView

ASSETS = Path(__file__).resolve().parent.parent / "assets"
TITLE = "hypoid · nonlinear hypoid gear mesh: jumps and impacts"
#: Worker threads for sweeps when served (the kernels release the GIL; 2 cores here, but a
#: slow dopri5 sweep of one session should not block a fast one of another).
THREADS = 4
#: Dashboard parameter -> URL query name (selection included, so a shared link shows the point).
URL_PARAMS = {n: n for n in ("tp", "zeta", *HARMONIC_PARAMS, "w_min", "w_max", "w_step", "method")}
URL_SELECTION = {"branch": "branch", "w": "w"}
#: The tabs, by the name the URL gives them (``tab=map``), and the map's view (``map_view=up``).
TABS = ("spectra", "map", "gallery", "bifurcation")
URL_MAP = {"tab": "tab", "view": "map_view"}

# HoloViews' Bokeh backend; in a notebook also BokehJS and Panel with every script and stylesheet
# inline (from the installed packages: the output works offline), see components/notebook.py
notebook_extension()


def ensure_thread_pool(n: int = THREADS) -> None:
    """Panel's thread pool (``config.nthreads``) so sweeps run off the event loop, and its busy
    count safe for the pool's threads (:func:`~hypoid.components.lifecycle.serialize_busy_count`)."""
    serialize_busy_count()
    if not pn.config.nthreads:
        pn.config.nthreads = n


def flag_text(run) -> str:
    """'' when every point of the run converged; else how many did not, and how they are drawn."""
    if run is None:
        return ""
    s = run.result.summary()
    parts = [f"{s[k]} {k.replace('_', ' ')}" for k in ("not_converged", "diverged") if s[k]]
    if not parts:
        return ""
    return (f"Flagged points: {' and '.join(parts)} of {s['points']} — hollow grey markers; their values "
            "are not a steady response (diverged points have none).")


class Dashboard(Viewer):
    """The whole app. Attributes are the components: ``controls``, ``units_controls``, ``spectra``,
    ``inspector``, ``gallery``, ``verdict``, ``downloads``; the state is ``params``, ``selection``,
    ``runner`` and ``display`` (the units: not part of a run)."""

    params = param.ClassSelector(class_=SweepParameters)
    selection = param.ClassSelector(class_=PointSelection)
    runner = param.ClassSelector(class_=SweepRunner)
    display = param.ClassSelector(class_=DisplaySettings)
    map_runner = param.ClassSelector(class_=MapRunner)
    map_state = param.ClassSelector(class_=MapState)
    height = param.Integer(default=None, bounds=(300, None), allow_None=True, doc="""
        Height (px) of the embedded dashboard: the controls and the main area scroll inside it,
        so the notebook output stays compact.  None: as tall as the content.  The served page
        (``servable``/``template``) ignores it.""")

    def __init__(self, sync_url: bool = True, **kw):
        kw.setdefault("params", SweepParameters())
        kw.setdefault("selection", PointSelection())
        kw.setdefault("runner", SweepRunner())
        kw.setdefault("display", DisplaySettings())
        kw.setdefault("map_runner", MapRunner())
        kw.setdefault("map_state", MapState())
        super().__init__(**kw)
        track(self)
        self.url_errors = ""
        if sync_url:
            self._sync_url()
        if pn.state.curdoc is not None and pn.state.curdoc.session_context is not None:
            # served: drop this session's runs and results when its session is destroyed
            pn.state.on_session_destroyed(self._on_session_destroyed)
            serve_resources_locally(pn.state.curdoc)
        # the first sweep runs inline, so the page opens with data (0.2 s at the defaults)
        self.runner.request(self.params.key(), threaded=False)
        if self.runner.run is None and self.runner.error:
            # values each valid alone but rejected together (a shared URL): open on the defaults
            self._open_on_defaults(self.runner.error)
        self.params.param.watch(self._request, [*URL_PARAMS, "table"])  # the table is not in the URL
        self.controls = Controls(params=self.params, defer=self.runner.after_landing)
        self.units_controls = UnitsControls(display=self.display, params=self.params, runner=self.runner)
        self.spectra = SpectrumView(runner=self.runner, selection=self.selection, display=self.display)
        self.inspector = InspectorView(runner=self.runner, selection=self.selection, display=self.display,
                                       orbits=self.spectra.orbits, defer=self.spectra.after_paint)
        # served, what follows a sweep (the URL, the harmonic sliders, the jumps and verdict, the
        # inspector) starts once the page has painted its spectra: see components/paint.py
        self.runner.deliver = self.spectra.after_paint
        self.gallery = GalleryView(runner=self.runner, display=self.display)
        self.bifurcation = BifurcationView(runner=self.runner, display=self.display)
        self.verdict = VerdictView(runner=self.runner, display=self.display)
        self.downloads = DownloadsView(runner=self.runner, display=self.display, map_runner=self.map_runner)
        self.map_view = OperatingMapView(runner=self.map_runner, params=self.params, selection=self.selection,
                                         display=self.display, state=self.map_state)
        # Always shown; only its value changes during a run.  Toggling ``visible`` (or a loading
        # spinner's classes) makes the browser re-lay out the whole page, measured at ~0.4 s
        # per toggle in headless Chromium here, which delayed the new spectra by over a second.
        self.progress = pn.indicators.Progress(value=self.runner.param.progress, max=self.runner.param.total,
                                               width=200, bar_color="primary", margin=(8, 10))
        self.alert = pn.pane.Alert(literal(self.runner.param.error), alert_type="danger",
                                   visible=pn.bind(bool, self.runner.param.error), sizing_mode="stretch_width")
        self.flags = pn.pane.Alert(pn.bind(flag_text, self.runner.param.run), alert_type="secondary",
                                   visible=pn.bind(lambda run: bool(flag_text(run)), self.runner.param.run),
                                   sizing_mode="stretch_width", css_classes=["flag-alert"])
        self.url_alert = pn.pane.Alert(self.url_errors, alert_type="warning", visible=bool(self.url_errors),
                                       sizing_mode="stretch_width")
        self.tabs = pn.Tabs(("Spectra & inspector", pn.Column(self.spectra, self.inspector,
                                                               sizing_mode="stretch_width")),
                            ("Operating map", self.map_view), ("Impact gallery", self.gallery),
                            ("Bifurcation diagram", self.bifurcation), dynamic=True,
                            active=TABS.index(self.map_state.tab), sizing_mode="stretch_width")
        self.tabs.param.watch(self._on_tab, ["active"])
        self.map_state.param.watch(self._on_tab_state, ["tab"])
        self._on_tab_state()
        # The verdict card has the full width; the buttons and the progress bar go below it and
        # wrap when narrow.  Beside it (the earlier layout) the 700 px of buttons left the card
        # no room in a notebook cell (~900-1,100 px with the 330 px controls column).
        self.main = pn.Column(self.verdict,
                              pn.FlexBox(self.downloads, self.progress, align_items="center",
                                         sizing_mode="stretch_width"),
                              self.alert, self.flags, self.url_alert, self.tabs, sizing_mode="stretch_width")

    def _open_on_defaults(self, error: str) -> None:
        defaults = SweepParameters()
        self.params.param.update(**{n: getattr(defaults, n) for n in URL_PARAMS})
        self.runner.request(self.params.key(), threaded=False)
        note = f"The URL's parameters were not applied ({markdown_literal(error)}); showing the defaults."
        self.url_errors = f"{self.url_errors} {note}".strip()

    def _on_tab(self, *events) -> None:
        self.map_state.tab = TABS[self.tabs.active]

    def _on_tab_state(self, *events) -> None:
        self.tabs.active = TABS.index(self.map_state.tab)
        self.bifurcation.shown = self.map_state.tab == "bifurcation"
        if self.map_state.tab == "map":
            self.map_view.active = True  # from now on the map follows the parameters

    def _on_session_destroyed(self, session_context) -> None:
        self.runner.close()
        self.map_runner.close()
        release_links(self.__panel__())  # else Panel's link registry keeps the whole dashboard
        with param.discard_events(self.inspector):
            self.inspector.sim = None

    def _request(self, *events) -> None:
        self.runner.request(self.params.key())
        self.map_view.request(self.params.key())

    def _sync_url(self) -> None:
        loc = pn.state.location
        if loc is None or pn.state.curdoc is None or pn.state.curdoc.session_context is None:
            return

        unapplied = {}

        def bad(values):  # the URL's text, quoted and escaped: it may be anything
            unapplied.update(values)
            self.url_errors = ("Some URL parameters were not applied: "
                               + ", ".join(markdown_literal(f"{k}={quoted(v)}") for k, v in unapplied.items()))

        url = UrlState(loc, on_error=bad, defer=self.runner.after_landing)
        url.sync(self.params, URL_PARAMS)
        url.sync(self.selection, URL_SELECTION)
        url.sync(self.map_state, URL_MAP)
        self.display.sync_url(url)

    def __panel__(self):
        """The embedded layout (a notebook cell): the controls column beside the main area; with
        ``height`` both scroll inside that height."""
        if self.height is None:
            return pn.Row(pn.Column(self.units_controls, self.controls, width=330), self.main,
                          sizing_mode="stretch_width")
        return pn.Row(pn.Column(self.units_controls, self.controls, width=340, height=self.height, scroll=True),
                      pn.Column(self.main, height=self.height, scroll=True, sizing_mode="stretch_width"),
                      height=self.height, sizing_mode="stretch_width")

    def template(self) -> pn.template.BootstrapTemplate:
        """The served page: the same components in the project's template."""
        ensure_thread_pool()
        tmpl = pn.template.BootstrapTemplate(
            title=TITLE, logo=str(ASSETS / "logo.svg"), favicon=str(ASSETS / "logo.svg"),
            sidebar=[self.units_controls, self.controls],
            main=[self.main], sidebar_width=340, header_background="#1f4e79",
            raw_css=[(ASSETS / "style.css").read_text()])
        with param.edit_constant(tmpl):  # (as a constructor argument it would read as a reference)
            tmpl.busy_indicator = SessionBusyIndicator(width=20, height=20)  # never set on a destroyed session
        tmpl.server_doc = _building_frozen(tmpl.server_doc)
        return tmpl

    def servable(self, title: str | None = None, location: bool = True, area: str = "main", target=None):
        """Serve in the template (``panel serve app.py``)."""
        return self.template().servable(title=title or "hypoid dashboard", location=location)


def _building_frozen(server_doc):
    """``server_doc`` building the page with the document's model graph frozen.

    Panel attaches each editable slider's JS callback with ``js_on_change``, and every such change
    makes Bokeh recompute the whole document's model graph (~860 models here): eight sliders cost
    ~1.2 s of the ~2.7 s a new session takes to build.  Frozen, the graph is recomputed once, when
    the page is complete; the document is the same.
    """
    from panel.io.document import init_doc

    def build(doc=None, title=None, location=True):
        doc = init_doc(doc)
        with doc.models.freeze():
            return server_doc(doc, title, location)

    return build

