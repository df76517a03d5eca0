"""Letting a served dashboard's objects go when their session ends (or a widget leaves the page).

Panel (1.9) registers every ``jslink``/``jscallback`` in ``panel.links.Callback.registry``, a
``WeakKeyDictionary`` keyed by the source widget.  The registered callback keeps its ``args``
strongly, and for an ``EditableFloatSlider`` those args (its slider) lead back to the key (its
text input), so the entry can never expire: each closed session kept its whole dashboard —
widgets, figures, results — 4 to 12 MB per session measured here.  Popping the entries of the
widgets we built, when we drop them, breaks that cycle; everything else is plain garbage then.

:func:`serve_resources_locally` is about a session's start: see there.
"""
from __future__ import annotations

import ctypes
import gc
import weakref

from panel.links import Callback
from panel.viewable import Viewable

#: Every dashboard object alive in this process (``hypoid serve`` reports the count).
_LIVE: "weakref.WeakSet" = weakref.WeakSet()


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
