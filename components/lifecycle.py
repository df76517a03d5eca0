"""Letting a served dashboard's objects go when their session ends (or a widget leaves the page).

Panel (1.9) registers every ``jslink``/``jscallback`` in ``panel.links.Callback.registry``, a
``WeakKeyDictionary`` keyed by the source widget.  The registered callback keeps its ``args``
strongly, and for an ``EditableFloatSlider`` those args (its slider) lead back to the key (its
text input), so the entry can never expire: each closed session kept its whole dashboard —
widgets, figures, results — 4 to 12 MB per session measured here.  Popping the entries of the
widgets we built, when we drop them, breaks that cycle; everything else is plain garbage then.

:func:`serve_resources_locally` is about a session's start: see there.

A session's document is destroyed *before* its session-destroyed callbacks run (Bokeh discards
the session, then calls the hooks; Panel's own clean-up and :meth:`SweepRunner.close` are such
hooks).  In between, a thread-pool job may still try to show something in that session: a
finished sweep, or the template's busy spinner, which Panel's ``state._update_busy`` sets from
whatever thread changed the server-wide busy count (every widget event is processed on the
pool when ``config.nthreads`` is set).  Updating a destroyed document raised in the pool
(``'DocumentCallbackManager' object has no attribute '_change_callbacks'``, ``UnsetValueError``)
and the server logged the traceback.  :func:`session_ended` tells such a document apart;
:class:`SessionBusyIndicator` and the runners use it to skip the update.
"""
from __future__ import annotations

import ctypes
import gc
import threading
import weakref

from panel.widgets.indicators import LoadingSpinner
from panel.links import Callback
from panel.viewable import Viewable

#: Every dashboard object alive in this process (``hypoid serve`` reports the count).
_LIVE: "weakref.WeakSet" = weakref.WeakSet()


def session_document():
    """The current document if it belongs to a server session (else None): what a thread-pool
    job started now must check with :func:`session_ended` before it shows anything."""
    from panel.io.state import state

    doc = state.curdoc
    return doc if doc is not None and doc.session_context is not None else None


def session_ended(doc) -> bool:
    """True once the server session of ``doc`` (a :func:`session_document`) was destroyed:
    Bokeh's and Panel's ``Document.destroy`` drop the session context first.  None (no server
    session: a notebook, a test) never ends."""
    return doc is not None and doc.session_context is None


def serialize_busy_count() -> None:
    """Make Panel's server-wide busy count change on one thread at a time (idempotent).

    With ``config.nthreads`` every widget event is processed on the pool, and each one adds itself
    to ``state._busy_counter`` and removes itself again, each a read-modify-write of that list
    under ``edit_readonly(state)``, which clears the parameters' read-only flags for the edit and
    then restores the flags it found.  Two pool threads interleaving there lose each other's
    updates (an event that has finished stays counted, so ``state.busy`` and the page's spinner
    stay on until the 30 s clean-up), restore each other's flags (``busy`` left writable), or find
    ``busy`` read-only in the middle of an edit: ``TypeError: Read-only parameter 'busy' cannot be
    modified``, which the server logged as a traceback in a full test run.  One re-entrant lock
    around the three methods that edit the count (the watcher that sets ``busy`` runs inside them)
    serializes the edits.
    """
    from panel.io.state import state

    if getattr(state, "_hypoid_busy_lock", None) is not None:
        return
    lock = threading.RLock()
    for name in ("_add_busy_event", "_remove_busy_event", "_cleanup_busy_counter"):
        def locked(*args, _method=getattr(state, name), **kwargs):
            with lock:
                return _method(*args, **kwargs)

        setattr(state, name, locked)
    state._hypoid_busy_lock = lock


class SessionBusyIndicator(LoadingSpinner):
    """The template's busy spinner, never updated on a destroyed document.

    Panel keeps every template's busy indicator in a server-wide list and sets them all from the
    thread that changed the busy count; a spinner whose session's document was already destroyed
    (its hooks, which unregister it, not yet run) must not be touched."""

    def _apply_update(self, events, msg, model, ref):
        from panel.io.state import state

        view = state._views.get(ref)
        doc = model.document if view is None else view[2]
        if model.document is None or session_ended(doc):
            return True  # nothing left to show it on
        try:
            return super()._apply_update(events, msg, model, ref)
        except AttributeError:
            if session_ended(doc) or model.document is None:
                return True  # destroyed while the update was being scheduled (another thread)
            raise


def track(obj) -> None:
    """Count ``obj`` among the live dashboards until it is garbage collected."""
    _LIVE.add(obj)


def live_count() -> int:
    return len(_LIVE)


def serve_resources_locally(doc) -> None:
    """Make the stylesheets of ``doc``'s components point at this server, not Panel's CDN.

    Panel points a component's stylesheets at the document's ``dist_url``, which it sets only
    when it renders the session's HTML page; until then (and for good if it never does) the URLs
    are cdn.holoviz.org ones.  A page whose websocket connects after the unused-session lifetime
    (8 tabs opening at once on 2 busy cores) finds its session discarded and gets a new one
    built without a page render: every stylesheet of that session came from the CDN, which an
    offline site cannot reach.  Setting the local path up front, as the page render would, keeps
    every session on the server's own files.
    """
    from panel.io.resources import LOCAL_DIST
    from panel.io.state import state

    if doc is None or doc.session_context is None:
        return
    rel = state.rel_path
    doc._template_variables.setdefault("dist_url", f"{rel}/{LOCAL_DIST}" if rel else LOCAL_DIST)


def release_links(*viewables) -> int:
    """Drop the link/callback registry entries of every object in the trees of ``viewables``
    (composite widgets included); returns how many entries were dropped.

    Only for objects that will not be rendered again: a dropped jslink is not re-created."""
    dropped = 0
    for root in viewables:
        if root is None:
            continue
        objs = root.select() if isinstance(root, Viewable) else [root]
        for obj in objs:
            if Callback.registry.pop(obj, None) is not None:
                dropped += 1
    return dropped


def release_memory() -> None:
    """Collect cycles and hand freed heap back to the OS (glibc keeps freed arenas otherwise,
    so RSS would only ever grow)."""
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def release_memory_soon() -> None:
    """:func:`release_memory` on the event loop's next turn: called from a session-destroyed
    callback, the dashboard is still referenced by the callbacks' frames, so collecting right
    there would keep it until the next automatic full collection."""
    from tornado.ioloop import IOLoop

    IOLoop.current().add_callback(release_memory)
