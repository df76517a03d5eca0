"""Editing a view's Bokeh document: where it is safe, and in one patch message."""
from __future__ import annotations

from contextlib import contextmanager

import panel as pn
from panel.io.state import set_curdoc


def on_document(model, fn) -> None:
    """Run ``fn`` (which edits Bokeh models) where it is safe: on a server, as a callback of
    the document's event loop (runs may finish on a worker thread); elsewhere, now."""
    doc = model.document
    if doc is not None and doc.session_context is not None:
        doc.add_next_tick_callback(fn)
    else:
        fn()


def behind_redraws(fn) -> None:
    """Run ``fn`` (a view's update that is not a figure's) behind the redraws already queued: on
    a server, as a callback of the session's event loop (after the spectra's, which a new run
    queues first); elsewhere, now.  Run on a worker thread instead, it would compete with the
    loop drawing the spectra and sending them to the page."""
    doc = pn.state.curdoc
    if doc is not None and doc.session_context is not None:
        doc.add_next_tick_callback(fn)
    else:
        fn()


def watch_behind_redraws(obj, names, fn) -> None:
    """Watch ``names`` of ``obj`` with ``fn`` (no arguments) called after the watchers of default
    precedence (the spectra's, which queue their redraw) and run :func:`behind_redraws`: the page
    gets the spectra first."""
    obj.param.watch(lambda _: behind_redraws(fn), names, precedence=1)


@contextmanager
def combined(model):
    """The edits made inside go to the page as one patch message (one repaint, and never a new
    label beside old data).

    Served (on the document's event loop, see :func:`on_document`), the edits are sent by
    Panel's ``pn.io.unlocked``: every event held in one ``PATCH-DOC`` message.  Bokeh's own
    ``unhold`` sends one message per changed model, and the page repaints between messages: a
    spectra update was ~14 messages, and the page painted each spectrum two or three times before
    the last one arrived (measured in Chromium, 25-80 ms a paint).  In a notebook Panel keeps the
    document held for good and sends the held changes over the comm when pushing
    (``pn.io.push_notebook``): an ``unhold`` there would dispatch them locally instead and end
    Panel's hold, so no update of an embedded dashboard reached the page; there the document is
    held only if nothing holds it."""
    doc = model.document
    if doc is not None and doc.session_context is not None:
        with set_curdoc(doc), pn.io.unlocked():
            yield
        return
    ours = doc is not None and doc.callbacks.hold_value is None
    if ours:
        doc.hold("combine")
    try:
        yield
    finally:
        if ours:
            doc.unhold()
