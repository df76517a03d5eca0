"""Self-contained HTML documents of Bokeh plots, tables and text that work offline.

One file, opened from disk with no network: BokehJS and its styles are inlined, the plots'
data travel in the page, and nothing refers to another file or URL.  Why not
``bokeh.embed.file_html(..., INLINE)`` or Panel's ``save``: once Panel is imported (HoloViews
imports it), Bokeh's resource collection picks up the ``__javascript__`` of *every* registered
model class, used or not, and Panel's ``ReactiveESM`` contributes a relative
``static/extensions/panel/.../es-module-shims.min.js`` script -- a failed request and a console
error from ``file://``; Panel's templates also link CDN CSS and icons.  Here the page is built
from :func:`bokeh.embed.components` (the document JSON and the embedding script) and only the
*inline* code of :func:`bokeh.embed.bundle.bundle_for_objs_and_resources`; the linked files it
also lists are dropped, which is safe because every model in the document is checked to be one
of Bokeh's own (their code is in the inline bundle).  :func:`find_references` then verifies the
finished page, and :meth:`OfflineDocument.render` refuses to return one that refers outside.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from html.parser import HTMLParser

from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup

#: Attributes that make a browser fetch (or navigate to) another resource.
URL_ATTRIBUTES = {"src", "href", "srcset", "data", "poster", "action", "formaction", "background",
                  "xlink:href", "manifest", "ping", "cite", "longdesc", "lowsrc", "dynsrc"}
#: Values that stay inside the page.
_LOCAL = re.compile(r"^\s*(data:|#|javascript:void|about:blank\s*$)", re.IGNORECASE)
_CSS_URL = re.compile(r"url\(\s*['\"]?([^'\")]+)|@import\s+['\"]([^'\"]+)", re.IGNORECASE)


@dataclass(frozen=True)
class Reference:
    """A reference from the page to something outside it."""

    tag: str
    attribute: str
    value: str


class _References(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.found: list[Reference] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if value is None:
                continue
            if name in URL_ATTRIBUTES and not _LOCAL.match(value):
                self.found.append(Reference(tag, name, value))
            elif name == "style":
                self._css(tag, value)
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        # script text is JavaScript, not markup: a URL string inside code (Bokeh's inline bundle
        # holds a lazy MathJax loader's CDN address) is not a reference unless that code runs,
        # and it runs only when a plot renders math, which no hypoid plot does
        if self._in_style:
            self._css("style", data)

    def _css(self, tag, text):
        for m in _CSS_URL.finditer(text):
            value = m.group(1) or m.group(2)
            if not _LOCAL.match(value):
                self.found.append(Reference(tag, "css url", value.strip()))


def find_references(page: str) -> list[Reference]:
    """Every attribute or CSS ``url()`` of ``page`` pointing outside it (absolute or relative)."""
    parser = _References()
    parser.feed(page)
    parser.close()
    return parser.found


def _bokeh_models(obj):
    """A Bokeh model of ``obj``: HoloViews objects are rendered, Bokeh models pass through."""
    from bokeh.model import Model

    if isinstance(obj, Model):
        return obj
    import holoviews as hv

    ensure_holoviews()
    return hv.render(obj, backend="bokeh")


def ensure_holoviews() -> None:
    """Select HoloViews' Bokeh backend (option builders such as ``hv.opts.Overlay`` need it)."""
    import holoviews as hv

    if hv.Store.current_backend != "bokeh" or "bokeh" not in hv.Store.renderers:
        # inline: called in a notebook, the loader it publishes must not fetch BokehJS from a CDN
        hv.extension("bokeh", logo=False, inline=True)


#: The page skeleton, tables and plot grids; autoescaped, so only Markup passes unescaped.
_TEMPLATES = Environment(loader=PackageLoader("hypoid.reporting", "templates"), autoescape=True,
                         undefined=StrictUndefined, keep_trailing_newline=True)

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto;
       max-width: 1200px; padding: 1.5em 2em 3em; color: #222; line-height: 1.45; }
h1 { color: #1f4e79; margin-bottom: 0.2em; } h2 { color: #1f4e79; border-bottom: 2px solid #d0dbe6;
     padding-bottom: 0.15em; margin-top: 1.8em; } h3 { margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #c8d2dc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #eef3f8; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: 0.3em; }
.plot { margin: 0.5em 0 1em; min-width: 0; } .grid { display: grid; gap: 0.6em 1em; }
.grid > .plot { margin: 0; } .note { color: #555; font-size: 0.9em; }
.ok { color: #1b5e20; font-weight: 600; } .bad { color: #b71c1c; font-weight: 600; }
.verdict { font-size: 1.15em; padding: 0.6em 1em; border-left: 5px solid #1f4e79; background: #f4f7fa; }
"""


class OfflineDocument:
    """An HTML page assembled in order from headings, text, tables and plots.

    Plots are HoloViews objects or Bokeh models; they share one Bokeh document (so sources can
    be shared and ranges linked) and are placed where they were added.
    """

    def __init__(self, title: str):
        self.title = title
        self._parts: list = []  # str (trusted HTML) or ("plots", [models], ncols)
        self._data: dict[str, object] = {}

    # -- content ---------------------------------------------------------------------------
    def heading(self, text: str, level: int = 2, anchor: str | None = None) -> None:
        ident = Markup(' id="{}"').format(anchor) if anchor else ""
        self._parts.append(Markup("<h{0}{1}>{2}</h{0}>").format(int(level), ident, text))

    def text(self, text: str, css: str | None = None) -> None:
        """A paragraph of plain text (escaped)."""
        cls = Markup(' class="{}"').format(css) if css else ""
        self._parts.append(Markup("<p{}>{}</p>").format(cls, text))

    def raw(self, markup: str) -> None:
        """Trusted markup, inserted as is (callers escape what they interpolate)."""
        self._parts.append(Markup(markup))

    def table(self, header: list[str], rows: list[list], caption: str | None = None,
              css: str | None = None) -> None:
        """A table; cells are escaped, numbers right-aligned.  A cell may be ``(text, class)``."""
        cells = [[c if isinstance(c, tuple) else
                  (c, "num" if isinstance(c, (int, float)) and not isinstance(c, bool) else None) for c in row]
                 for row in rows]
        self._parts.append(Markup(_TEMPLATES.get_template("table.html.j2").render(
            header=header, rows=cells, caption=caption, css=css)))

    def plot(self, obj):
        """Add one plot (full width); returns its Bokeh model (e.g. to link ranges)."""
        return self.plots([obj], ncols=1)[0]

    def plots(self, objs: list, ncols: int = 2) -> list:
        """Add plots side by side in a grid of ``ncols`` columns; returns their Bokeh models."""
        models = [_bokeh_models(o) for o in objs]
        self._parts.append(("plots", models, ncols))
        return models

    def data(self, ident: str, obj) -> None:
        """Machine-readable JSON in the page (``<script type="application/json" id=...>``)."""
        self._data[ident] = obj

    # -- output ----------------------------------------------------------------------------
    def models(self) -> list:
        return [m for part in self._parts if isinstance(part, tuple) for m in part[1]]

    def render(self) -> str:
        """The page as one string; raises ``RuntimeError`` if anything would be fetched."""
        from bokeh.document import Document
        from bokeh.embed import components
        from bokeh.embed.bundle import bundle_for_objs_and_resources
        from bokeh.resources import INLINE

        models = self.models()
        body: list[str] = []
        script = ""
        js_raw: list[str] = []
        css_raw: list[str] = []
        if models:
            _check_bokeh_only(models)
            # One document for all plots, roots added with the model index frozen: otherwise
            # every add_root re-walks the whole document (quadratic; 20 s for the paper's 41
            # plots).  components() then embeds this document as it is.
            document = Document()
            with document.models.freeze():
                for m in models:
                    document.add_root(m)
            script, divs = components(models)
            bundle = bundle_for_objs_and_resources(models, INLINE)
            # bundle.js_files / css_files are the unused extension files (see module docstring)
            js_raw, css_raw = list(bundle.js_raw), list(bundle.css_raw)
            it = iter(divs)
        plots = _TEMPLATES.get_template("plots.html.j2")
        for part in self._parts:
            if isinstance(part, tuple):
                _, ms, ncols = part
                body.append(Markup(plots.render(divs=[next(it) for _ in ms], ncols=ncols)))
            else:
                body.append(part)
        data = [(ident, json.dumps(obj, default=_json_default).replace("</", "<\\/"))
                for ident, obj in self._data.items()]
        page = _TEMPLATES.get_template("page.html.j2").render(
            title=self.title, style=STYLE, css_raw=css_raw, js_raw=js_raw, body=body, data=data, script=script)
        refs = find_references(page)
        if refs:
            raise RuntimeError(f"the page would load {len(refs)} outside resource(s), e.g. {refs[0]}")
        return page


def _check_bokeh_only(models) -> None:
    """Only Bokeh's own models: their code is in the inline bundle, extensions' is not."""
    for root in models:
        for m in root.references():
            module = type(m).__view_module__.split(".")[0]
            if module != "bokeh":
                raise RuntimeError(f"{type(m).__name__} comes from the {module!r} Bokeh extension, "
                                   "whose code an offline page would have to link")


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


__all__ = ["OfflineDocument", "Reference", "ensure_holoviews", "find_references"]
