"""Helpers shared by several test modules (test modules import from here, never from each other).

Expensive results shared by several modules are computed once per test process (cached here, so
a module-scoped fixture elsewhere is not needed and does not recompute them); treat them as
read-only:

* :func:`paper_sweep` -- the paper's full default sweep at one load (and damping ratio, method);
* :func:`paper_jumps` -- :func:`hypoid.analysis.jumps.find_jumps` (refined) of such a sweep;
* :func:`paper_branches` -- :func:`hypoid.compute_branches` of a paper load over a frequency band;
* :func:`embedded_json`, :func:`parse`, :func:`assert_self_contained`, :func:`roots` -- reading
  the offline HTML reports;
* :func:`tca_frame` -- a plausible tooth-contact-analysis table (Table 2 with another k and eta).
"""
from __future__ import annotations

import functools
import json
import re
from html.parser import HTMLParser

import hypoid
from hypoid.reporting.offline import find_references

PAPER_LOADS = (0.99, 1.37, 2.01, 2.81, 3.27)


def paper_sweep(tp: float, zeta: float = 0.04, method: str = "rk4") -> hypoid.SweepResult:
    """The paper's sweep (w = 0.1..2.5 step 0.01, up and down) at one load (cached)."""
    return _paper_sweep(float(tp), float(zeta), method)


def paper_jumps(tp: float, zeta: float = 0.04):
    """The refined jump analysis (``find_jumps``) of :func:`paper_sweep` ``(tp, zeta)`` (cached;
    it costs about twice the sweep)."""
    return _paper_jumps(float(tp), float(zeta))


def paper_branches(tp: float, w_min: float, w_max: float, zeta: float = 0.04, **options):
    """``compute_branches(LoadCase.from_table(tp, zeta=zeta), w_min, w_max, **options)`` (cached:
    a continuation costs seconds; Tp 2.01 over 0.8..1.1 and Tp 0.99 over 1.6..2.1 serve several
    modules)."""
    return _paper_branches(float(tp), float(w_min), float(w_max), float(zeta), tuple(sorted(options.items())))


# The caches key on normalised positional arguments: lru_cache tells f(x) from f(x, zeta=0.04).
@functools.lru_cache(maxsize=None)
def _paper_sweep(tp, zeta, method):
    return hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=zeta), method=method)


@functools.lru_cache(maxsize=None)
def _paper_jumps(tp, zeta):
    from hypoid.analysis.jumps import find_jumps

    return find_jumps(_paper_sweep(tp, zeta, "rk4"))


@functools.lru_cache(maxsize=None)
def _paper_branches(tp, w_min, w_max, zeta, options):
    return hypoid.compute_branches(hypoid.LoadCase.from_table(tp, zeta=zeta), w_min, w_max, **dict(options))


# -- offline HTML pages ---------------------------------------------------------------------------
def embedded_json(page: str, ident: str):
    """The JSON a page embeds as ``<script type="application/json" id="ident">``."""
    m = re.search(rf'<script type="application/json" id="{ident}">(.*?)</script>', page, re.S)
    assert m, f"no {ident} data in the page"
    return json.loads(m.group(1).replace("<\\/", "</"))


class Tags(HTMLParser):
    """Every start tag with its attributes, and the text of each table row's cells."""

    def __init__(self):
        super().__init__()
        self.tags, self.rows, self._row, self._cell = [], [], None, None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(page: str) -> Tags:
    t = Tags()
    t.feed(page)
    return t


def assert_self_contained(page: str) -> None:
    """No outside reference: every src/href inline, no script src, no URL outside inline JS."""
    assert find_references(page) == []
    for tag, attrs in parse(page).tags:
        for name in ("src", "href"):
            value = attrs.get(name)
            if value is not None:
                assert value.startswith(("data:", "#")), (tag, name, value)
        assert not (tag == "script" and "src" in attrs), attrs
    # the only URL in the page is Bokeh's lazy MathJax loader, a string inside inline JavaScript
    scripts = re.findall(r"<script[^>]*>(.*?)</script>", page, re.S)
    outside = re.sub(r"<script[^>]*>.*?</script>", "", page, flags=re.S)
    assert not re.search(r"https?://", outside)
    assert any("mathjax" in s for s in scripts)


def roots(page: str) -> int:
    """Bokeh roots embedded in a page."""
    return len(re.findall(r"data-root-id=", page))


# -- tooth-contact tables -------------------------------------------------------------------------
def observed_page(browser, width: int = 1300, height: int = 900):
    """A new page of a Playwright ``browser`` that records its console and page errors
    (``page.errors``) and the URL of every request it makes (``page.requests``)."""
    page = browser.new_page(viewport={"width": width, "height": height})
    page.errors, page.requests = [], []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.on("request", lambda r: page.requests.append(r.url))
    return page


def tca_frame(eta=0.80):
    """Table 2 with stiffer k, a second k harmonic and another eta: a plausible TCA output."""
    f = hypoid.default_table().frame.copy()
    f["eta"] = eta
    f["k_a1"] *= 1.5
    f["k_a2"] = [0.02, 0.015, 0.01, 0.008, 0.006]
    f["k_phase2_pi"] = [0.3, 0.35, 0.4, 0.5, 0.6]
    return f


def stop_process(proc, grace: float) -> None:
    """Terminate a server subprocess; kill it if it has not exited after ``grace`` seconds."""
    import subprocess

    proc.terminate()
    try:
        proc.wait(grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
