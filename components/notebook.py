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
* HoloViews displays its objects through Panel but calls ``_render_model`` and
  ``render_mimebundle`` itself, skipping that patch (``Renderer._render_panel``), so each plot
  output still linked four CDN stylesheets (loading, listpanel, theme default and native).
  :func:`inline_stylesheets` is registered as a Panel preprocessing hook -- the mechanism Panel
  and HoloViews use to post-process every rendered root (``Viewable._preprocessing_hooks``, a
  class attribute without a public setter) -- and applies the same patch to those roots.

``components.dashboard`` calls :func:`extension` on import, so a bare ``Dashboard()`` cell works
offline.  Outside a notebook kernel only the Bokeh backend is selected: a served page takes its
resources from the server (:func:`components.lifecycle.serve_resources_locally`).
"""
from __future__ import annotations

import holoviews as hv
import panel as pn
from bokeh.models import UIElement
from panel.io.notebook import patch_inline_stylesheets
from panel.viewable import Viewable


def in_kernel() -> bool:
    """True inside a Jupyter kernel (IPython with a kernel), where output goes to a notebook."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    ip = get_ipython()
    return ip is not None and hasattr(ip, "kernel")


def inline_stylesheets(viewable, root, changed=None, old_models=None) -> None:
    """Panel preprocessing hook: with ``pn.config.inline`` (notebook output), every CDN
    stylesheet of a newly rendered root's components becomes an inline stylesheet.

    Only for a whole root (``changed is viewable``; Panel patches later additions itself) and
    never in a served session (its page gets the stylesheets from the server)."""
    if not pn.config.inline or changed is not viewable:
        return
    doc = root.document
    if doc is not None and doc.session_context is not None:
        return
    for model in root.select({"type": UIElement}):
        patch_inline_stylesheets(model)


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
