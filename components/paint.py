"""The page's report that it has painted new spectra, and the work that waits for it.

On a 2-core machine the page's paint of a new sweep (~60-120 ms in Chromium, most of it BokehJS
reading CSS custom properties) shares the cores with the server, and every message that reaches
the page before the paint adds DOM changes the paint must restyle.  So what follows a sweep but
is not its spectra -- the URL, the mesh-harmonic sliders that move with the load, the inspector's
time history, the jump location and the verdict -- starts once the page says it has painted:
two animation frames after the spectra's new data (the first frame paints it, the second starts
after that paint), a one-line JavaScript callback on the marker source sets ``painted`` of a
:class:`PagePaint` (a Bokeh data model: synced, drawn by nothing), and that change reaches the
server as the report.  (Not a property of the source itself: any change of a data source makes
BokehJS recompute and repaint every glyph drawing it, a second paint per step.)

A client that never paints (a hidden tab, whose animation frames wait; a websocket client without
a renderer) gets the waiting work after :data:`FALLBACK_MS`; a page closed meanwhile gets none.
Outside a server session (a notebook, a test) nothing waits.
"""
from __future__ import annotations

import logging

from bokeh.core.properties import Float
from bokeh.model import DataModel
from bokeh.models import ColumnDataSource, CustomJS

log = logging.getLogger(__name__)

#: How long work waits for a report that does not come, ms.
FALLBACK_MS = 2000

#: The page's side: report the paint of new data (the page's clock, ms).
REPORT_JS = """
requestAnimationFrame(() => requestAnimationFrame(() => { report.painted = performance.now() }))
"""


class PagePaint(DataModel):
    """Where the page reports that it painted new data."""

    painted = Float(default=0, help="The page's clock (ms) when it last painted new data")


class PaintReport:
    """Work waiting for the page to paint ``source``'s latest data (see the module docstring)."""

    def __init__(self, source: ColumnDataSource, served: bool):
        """``served``: the source is shown by a server session (else nothing ever waits, and the
        page sends no reports: a notebook's comm has no use for them)."""
        self.source = source
        self.served = served
        self._waiting: dict = {}  # callables, in order, each once
        self._drawn = 0  # server-side data changes awaiting a report (a generation counter)
        self._reported = 0
        if served:
            self.report = PagePaint(name=f"paint-report-{source.name}")
            source.js_on_change("data", CustomJS(args={"report": self.report}, code=REPORT_JS))
            self.report.on_change("painted", self._on_report)

    def _session_doc(self):
        doc = self.source.document
        return doc if self.served and doc is not None and doc.session_context is not None else None

    def drawn(self) -> None:
        """The server has just changed the source's data (call on the document's event loop)."""
        doc = self._session_doc()
        if doc is None:
            return
        self._drawn += 1
        generation = self._drawn
        doc.add_timeout_callback(lambda: self._fallback(generation), FALLBACK_MS)

    @property
    def awaiting(self) -> bool:
        """New data was sent and the page has not reported painting it."""
        return self._reported < self._drawn

    def after_paint(self, fn) -> None:
        """Call ``fn()`` once the page has painted the data last sent; now if that is done.
        Call on the document's event loop (or outside a server session)."""
        if self.awaiting and self._session_doc() is not None:
            self._waiting[fn] = None
        else:
            fn()

    def _on_report(self, attr, old, new) -> None:
        # (the report does not say which data it painted: the latest is the likely one, and
        # nothing is lost by releasing a little early)
        self._release()

    def _fallback(self, generation: int) -> None:
        if generation != self._drawn or not self.awaiting:
            return  # reported, or newer data sent since (its own fallback is due)
        if not self._page_connected():
            # the page is gone and its session ends soon: work started now would still run when
            # the session is destroyed, and hold the dashboard past the collection that follows
            self._waiting, self._reported = {}, self._drawn
            return
        self._release()

    def _page_connected(self) -> bool:
        doc = self._session_doc()
        session = getattr(doc.session_context, "_session", None) if doc is not None else None
        return session is None or session.connection_count > 0  # (unknown: assume it is there)

    def _release(self) -> None:
        self._reported = self._drawn
        waiting, self._waiting = list(self._waiting), {}
        for fn in waiting:
            try:
                fn()
            except Exception:  # one view's failure must not keep the others waiting
                log.exception("an update after the paint failed")
