"""Notebook output that works offline: every script and stylesheet from the installed packages.

By default ``hv.extension("bokeh")`` and ``pn.extension()`` make the notebook page load BokehJS
from cdn.bokeh.org and Panel's bundle, es-module-shims and every component's stylesheet from
cdn.holoviz.org: without internet every plot output and the dashboard stay empty.  Both
libraries have an *inline* mode for this; :func:`extension` switches all of it on:

* ``hv.extension("bokeh", inline=True)`` publishes BokehJS, Panel's bundle and es-module-shims,
  read from the installed ``bokeh`` and ``panel`` packages, in the cell's output;
* ``pn.config.inline = True`` makes Panel replace each component's CDN stylesheet link with the
  stylesheet's text from the installed package (``panel.io.notebook.patch_inline_stylesheets``)
  when it displays an object, and for components added later (``Viewable._preprocess``).
  ``hv.extension(inline=True)`` does not set it;
* that patch misses two cases: HoloViews displays its objects through Panel but calls
  ``_render_model`` and ``render_mimebundle`` itself (``Renderer._render_panel``), so each plot
  output still linked four CDN stylesheets (loading, listpanel, theme default and native); and
  a text pane's update (verdict, inspector) re-sends its stylesheets from Panel's cache, which
  still links the CDN (three panes, twelve failed requests per preset click).
  :func:`inline_stylesheets`, registered as a Panel preprocessing hook -- the mechanism Panel
  and HoloViews use to post-process every rendered root (``Viewable._preprocessing_hooks``, a
  class attribute without a public setter) -- points those stylesheets at the installed
  files' text instead.

``components.dashboard`` calls :func:`extension` on import, so a bare ``Dashboard()`` cell works
offline.  Outside a notebook kernel only the Bokeh backend is selected: a served page takes its
resources from the server (:func:`components.lifecycle.serve_resources_locally`).
"""
from __future__ import annotations

import base64
import functools

import holoviews as hv
import panel as pn
from bokeh.models import ImportedStyleSheet, UIElement
from panel.io.resources import CDN_DIST, DIST_DIR, LOCAL_DIST
from panel.viewable import Viewable


def in_kernel() -> bool:
    """True inside a Jupyter kernel (IPython with a kernel), where output goes to a notebook."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    ip = get_ipython()
    return ip is not None and hasattr(ip, "kernel")


@functools.lru_cache(maxsize=None)
def _data_url(path: str) -> str | None:
    """A Panel dist file (``css/markdown.css``) as a ``data:`` URL; None if not installed."""
    f = DIST_DIR / path
    if not f.is_file():
        return None
    return "data:text/css;base64," + base64.b64encode(f.read_bytes()).decode("ascii")


def _embed(sheet: ImportedStyleSheet) -> None:
    """Point a stylesheet that links Panel's CDN at the installed file's text (a data: URL), in
    place, as Panel's own ``patch_stylesheet`` rewrites it for a server's dist path."""
    url = sheet.url
    if url.startswith(CDN_DIST):
        data = _data_url(url[len(CDN_DIST):].split("?")[0])
        if data is not None:
            sheet.url = data


def inline_stylesheets(viewable, root, changed=None, old_models=None) -> None:
    """Panel preprocessing hook: with ``pn.config.inline`` (notebook output), every stylesheet
    of the rendered root that links Panel's CDN links the installed file's text instead.

    In place, as ``data:`` URLs, and also in Panel's per-document stylesheet cache: Panel builds
    a component's stylesheet list again on every update of a text pane (``Markdown._update``
    sends all its properties) from that cache, and with its own inline patch (which swaps in
    new ``InlineStyleSheet`` objects and leaves the cache on the CDN) each verdict or inspector
    text change linked the CDN stylesheets again.  Never in a served session (its page gets
    the stylesheets from the server)."""
    if not pn.config.inline:
        return
    view = pn.state._views.get(root.ref["id"])  # (viewable, root, doc, comm) once displayed
    doc = view[2] if view is not None else root.document
    if doc is not None and doc.session_context is not None:
        return
    for model in root.select({"type": UIElement}):
        for sheet in model.stylesheets:
            if isinstance(sheet, ImportedStyleSheet):
                _embed(sheet)
    # Panel's cache of each document's stylesheets by URL (``state._stylesheets``; the root is
    # not in its document yet, so every notebook document's cache is visited).  The first render
    # runs in Panel's 'cdn' resource mode and caches the CDN URLs; an update runs in the default
    # 'server' mode and asks for ``static/extensions/panel/css/loading.css``, which Panel then
    # maps back to the CDN: the same embedded sheet is cached under that name too.
    for cached_doc, cache in list(pn.state._stylesheets.items()):
        if cached_doc.session_context is not None:
            continue
        for url, sheet in list(cache.items()):
            if not isinstance(sheet, ImportedStyleSheet):
                continue
            _embed(sheet)
            if url.startswith(CDN_DIST):
                cache.setdefault(LOCAL_DIST + url[len(CDN_DIST):].split("?")[0], sheet)


def extension(logo: bool = False) -> None:
    """Load HoloViews' Bokeh backend and, in a notebook, BokehJS and Panel with every script and
    stylesheet inline.  Call it instead of ``hv.extension("bokeh")`` / ``pn.extension()`` (a
    later ``pn.extension()`` without ``inline=False`` keeps the inline mode); calling it again
    publishes the loader again, which a re-run cell needs."""
    if in_kernel():
        pn.config.inline = True  # before hv.extension: Panel's notebook loader reads it too
        if inline_stylesheets not in Viewable._preprocessing_hooks:
            Viewable._preprocessing_hooks.append(inline_stylesheets)
    hv.extension("bokeh", logo=logo, inline=True)
