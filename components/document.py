"""Editing a view's Bokeh document: where it is safe, and in one patch message."""
from __future__ import annotations

from contextlib import contextmanager


def on_document(model, fn) -> None:
    """Run ``fn`` (which edits Bokeh models) where it is safe: on a server, as a callback of
    the document's event loop (runs may finish on a worker thread); elsewhere, now."""
    doc = model.document
    if doc is not None and doc.session_context is not None:
        doc.add_next_tick_callback(fn)
    else:
        fn()


@contextmanager
def combined(model):
    """The edits made inside go to the page as one patch message (one repaint, and never a new
    label beside old data).

    Served, ``model``'s document is held and released around the edits (the release also flushes
    a hold Panel may have placed).  In a notebook Panel keeps the document held for good and sends
    the held changes over the comm when pushing (``pn.io.push_notebook``): an ``unhold`` there
    would dispatch them locally instead and end Panel's hold, so no update of an embedded
    dashboard reached the page; there the document is held only if nothing holds it."""
    doc = model.document
    served = doc is not None and doc.session_context is not None
    ours = doc is not None and (served or doc.callbacks.hold_value is None)
    if ours:
        doc.hold("combine")
    try:
        yield
    finally:
        if ours:
            doc.unhold()

