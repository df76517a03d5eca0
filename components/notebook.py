"""Notebook output that works offline: every script and stylesheet from the installed packages.

By default ``hv.extension("bokeh")`` and ``pn.extension()`` make the notebook page load BokehJS
from cdn.bokeh.org and Panel's bundle, es-module-shims and every component's stylesheet from
cdn.holoviz.org: without internet every plot output and the dashboard stay empty.  Both
libraries have an *inline* mode for this, and it takes the two switches together:

* ``hv.extension("bokeh", inline=True)`` publishes BokehJS, Panel's bundle and es-module-shims
  (read from the installed ``bokeh`` and ``panel`` packages) in the cell's output;
* ``pn.config.inline = True`` is what Panel checks when it renders an output (HoloViews plots
  render through Panel too): it then replaces each component's CDN stylesheet link with the
  stylesheet's text from the installed package (``panel.io.notebook.patch_inline_stylesheets``),
  also for components added later (``Viewable._preprocess``).  ``hv.extension(inline=True)``
  does not set it, so without it the outputs still link five to eleven CDN stylesheets.

:func:`extension` does both; ``components.dashboard`` calls it on import, so a bare
``Dashboard()`` cell works offline.  Outside a notebook kernel both are no-ops (Panel reads
``config.inline`` only when rendering notebook output; the served page takes its resources
from the server, see :func:`components.lifecycle.serve_resources_locally`).
"""
from __future__ import annotations

import holoviews as hv
import panel as pn


def extension(logo: bool = False) -> None:
    """Load HoloViews' Bokeh backend and Panel for notebook output, with every resource inline.

    Safe to call more than once (HoloViews then publishes the loader again: a re-run cell still
    finds BokehJS).  Call it *instead of* ``hv.extension("bokeh")`` / ``pn.extension()``; a later
    ``pn.extension()`` without arguments keeps the inline mode."""
    pn.config.inline = True  # before hv.extension: Panel's notebook loader reads it too
    hv.extension("bokeh", logo=logo, inline=True)
