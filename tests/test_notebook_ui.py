"""examples/quickstart.ipynb in real Jupyter clients, offline: JupyterLab and Notebook 7 in headless
Chromium (Playwright), served by one Jupyter server on a loopback port for the module.

Per frontend the quickstart is opened and run (Run All) once, then: no cell error, every plot
drawn (canvases through the shadow roots), no request to any other host (each one is aborted and
counted), no console error; the embedded dashboard follows its controls (preset, Tp slider,
units switch, a click on a spectrum, downloads), each change checked against what the kernel
computes independently (``hypoid.sweep``) and read back from BokehJS; its layout holds in the
notebook's width.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hypoid
from dashboard_browser import chromium_path, point_xy, slider_handle, spectrum_data, wait_for_spectra
from jupyter_browser import canvas_count, cell_errors, jupyter_server, offline_page, open_notebook, run_all_cells

pytestmark = [pytest.mark.ui,
              pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")]
pytest.importorskip("playwright")
pytest.importorskip("jupyterlab")
pytest.importorskip("notebook")

QUICKSTART = Path(__file__).resolve().parent.parent / "examples" / "quickstart.ipynb"
FRONTENDS = ("lab", "notebook")
#: Canvases of the quickstart: 2 HoloViews plots, then the dashboard's 2 spectra and 4 inspector
#: plots; each Bokeh plot draws two canvases.
MIN_CANVASES = 2 * (2 + 2 + 4)


@pytest.fixture(scope="module")
def server():
    # one copy per frontend: each gets its own file, session and fresh kernel
    with jupyter_server({f"{f}/quickstart.ipynb": QUICKSTART for f in FRONTENDS}) as s:
        yield s


@pytest.fixture(scope="module", params=FRONTENDS)
def notebook(request, server, browser):
    """The quickstart opened in one frontend and run top to bottom; the page stays open for the
    frontend's tests."""
    base, root, log = server
    page = offline_page(browser, base)
    try:
        open_notebook(page, base, f"{request.param}/quickstart.ipynb", request.param)
        # Errors the frontend logs while it starts, before any cell runs, are its own (Notebook
        # 7.6 logs "Failed to restore the file browser ..." and "Cannot read properties of
        # undefined (reading 'schema')" here); from the first cell on, every error counts.
        page.frontend_errors = list(page.errors)
        if page.frontend_errors:
            print(f"\n{request.param}: the frontend's own console errors at start-up: {page.frontend_errors}")
        page.errors.clear()
        run_all_cells(page)
        wait_for_spectra(page)
        yield request.param, page
    finally:
        page.context.close()


#: JS: the number shown by the verdict card's indicator (its text is in the host's shadow root).
JS_RATIO = """(e) => {
  const m = (e.shadowRoot || e).textContent.match(/max Fd STD \\/ Fs \\(–\\)\\s*([0-9.]+)/);
  return m ? parseFloat(m[1]) : null;
}"""


def _ratio_element(page):
    return page.locator(".verdict .bk-panel-models-markup-HTML").first.element_handle()


def _verdict_ratio(page) -> float:
    value = _ratio_element(page).evaluate(JS_RATIO)
    assert value is not None, "no ratio in the verdict card"
    return value


def _wait_js(page, js: str, arg=None, timeout: float = 60.0):
    """The first truthy value of the JS function ``js(arg)``, polled in the page."""
    return page.wait_for_function(js, arg=arg, timeout=timeout * 1000, polling=100).json_value()


#: JS: arm a timer: ``__upd.t`` is when the Fd STD markers next receive new data, ``__upd.t0``
#: the pointerdown that starts the interaction (both performance.now()).
JS_ARM = """() => {
  window.__upd = {t0: null, t: null};
  if (window.__upd_installed) return true;
  window.__upd_installed = true;
  document.addEventListener('pointerdown', () => { if (__upd.t0 === null) __upd.t0 = performance.now(); }, true);
  for (const doc of Bokeh.documents) {
    if (!doc.get_model_by_name('markers-fd_std')) continue;
    doc.on_change((e) => {
      if (__upd.t0 !== null && __upd.t === null && e.attr === 'data' && e.model && e.model.name === 'markers-fd_std')
        __upd.t = performance.now();
    });
  }
  return true;
}"""

#: JS: every non-spectrum plot of the dashboard's document (the inspector's four) with, per axis,
#: its range and the extent of the data its glyphs draw, read from BokehJS.
JS_INSPECTOR_RANGES = """() => {
  for (const doc of Bokeh.documents) {
    if (!doc.get_model_by_name('markers-fd_std')) continue;
    const models = doc.all_models instanceof Set ? [...doc.all_models] : [...doc._all_models.values()];
    const out = [];
    for (const p of models) {
      if (p.type !== 'Figure' && p.type !== 'Plot') continue;
      if (p.name && p.name.startsWith('spectrum-')) continue;
      const ext = {x: [Infinity, -Infinity], y: [Infinity, -Infinity]};
      for (const r of p.renderers) {
        if (!r.glyph || !r.data_source || !r.data_source.data) continue;
        const data = r.data_source.data instanceof Map ? Object.fromEntries(r.data_source.data) : r.data_source.data;
        for (const [ax, props] of [['x', ['x', 'x0', 'x1']], ['y', ['y', 'y0', 'y1']]])
          for (const prop of props) {
            const spec = r.glyph[prop];
            const col = spec && typeof spec === 'object' && 'field' in spec ? data[spec.field] : null;
            if (!col) continue;
            for (const v of col) if (Number.isFinite(v)) {
              ext[ax][0] = Math.min(ext[ax][0], v); ext[ax][1] = Math.max(ext[ax][1], v); }
          }
      }
      if (!Number.isFinite(ext.x[0])) continue;  // the Poincaré section, empty until requested
      out.push({ylabel: p.left.length ? p.left[0].axis_label : null,
                x: [p.x_range.start, p.x_range.end], y: [p.y_range.start, p.y_range.end],
                data_x: ext.x, data_y: ext.y});
    }
    return out;
  }
  return null;
}"""


def _contained(plots) -> bool:
    return bool(plots) and all(p["data_x"][0] <= p["data_x"][1] and p["x"][0] <= p["data_x"][0]
                               and p["data_x"][1] <= p["x"][1] and p["y"][0] <= p["data_y"][0]
                               and p["data_y"][1] <= p["y"][1] for p in plots)


def test_quickstart_runs_and_draws_offline(notebook):
    frontend, page = notebook
    assert cell_errors(page) == []
    assert canvas_count(page) >= MIN_CANVASES
    assert page.external == [], f"{len(page.external)} requests to other hosts: {page.external[:5]}"
    assert page.errors == [], page.errors


def test_layout_fits_the_notebook_cell(notebook):
    frontend, page = notebook
    verdict = page.locator(".verdict-text").first.bounding_box()
    assert verdict["width"] >= 250
    heading = page.locator(".verdict-text h3").first.bounding_box()
    csv = page.locator("button:has-text('Download CSV')").first.bounding_box()
    overlap = not (csv["x"] >= heading["x"] + heading["width"] or heading["x"] >= csv["x"] + csv["width"]
                   or csv["y"] >= heading["y"] + heading["height"] or heading["y"] >= csv["y"] + csv["height"])
    assert not overlap, (heading, csv)
    # the spectra start right below the verdict row and the tabs, not a screen further down
    spectrum = page.locator(".orbits-toggle").first.bounding_box()
    assert spectrum["y"] - (verdict["y"] + verdict["height"]) < 400


def test_preset_updates_the_verdict_and_the_spectra(notebook):
    frontend, page = notebook
    tp = 1.37 if frontend == "lab" else 2.81  # a change in each frontend's kernel
    expected = hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=0.04))
    ratio = expected.summary()["max_std_over_fs"]
    assert abs(_verdict_ratio(page) - ratio) > 1e-3  # the shown verdict is another load's
    page.evaluate(JS_ARM)
    page.get_by_role("button", name=f"{tp:g}", exact=True).first.click()
    shown = _wait_js(page, """(n) => { const d = window.__upd.t !== null && (function () {
        for (const doc of Bokeh.documents) { const m = doc.get_model_by_name('markers-fd_std');
          if (m) return m.data instanceof Map ? Object.fromEntries(m.data) : m.data; } })();
      return d ? {value: Array.from(d.value), branch: Array.from(d.branch), t: __upd.t - __upd.t0} : null; }""")
    print(f"\n{frontend}: preset {tp:g} -> new spectra in the page after {shown['t'] / 1000:.2f} s")
    branch = np.array(shown["branch"])
    for d in ("up", "down"):
        np.testing.assert_allclose(np.array(shown["value"])[branch == d], expected.branch(d)["fd_std"].values,
                                   rtol=1e-9, atol=1e-12)
    # the verdict card lands with the jump analysis, a moment after the spectra
    page.wait_for_function(f"([e, r]) => {{ const v = ({JS_RATIO})(e); return v !== null && Math.abs(v - r) < 6e-4; }}",
                           arg=[_ratio_element(page), ratio], timeout=60000, polling=100)
    assert _verdict_ratio(page) == pytest.approx(ratio, abs=6e-4)
    assert page.external == [], page.external
    assert page.errors == [], page.errors


def test_tp_slider_reruns_the_sweep(notebook):
    frontend, page = notebook
    before = spectrum_data(page, "fd_std")["value"]
    page.evaluate(JS_ARM)
    handle = slider_handle(page, "tp-slider")
    handle.scroll_into_view_if_needed()
    box = handle.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 40, y, steps=5)
    page.mouse.up()
    _wait_js(page, "() => window.__upd.t !== null")
    after = spectrum_data(page, "fd_std")["value"]
    assert after != before and len(after) == len(before)
    assert page.errors == [], page.errors


def test_units_switch_keeps_the_inspector_data_in_view(notebook):
    frontend, page = notebook
    plots = page.evaluate(JS_INSPECTOR_RANGES)
    assert len(plots) == 4 and _contained(plots), plots
    page.evaluate(f"() => {{ window.__inspectorRanges = {JS_INSPECTOR_RANGES}; }}")
    physical = "(p) => p.ylabel && /\\((µm|N|m\\/s)/.test(p.ylabel)"
    in_view = ("(q) => q.x[0] <= q.data_x[0] && q.data_x[1] <= q.x[1] && q.y[0] <= q.data_y[0] && "
               "q.data_y[1] <= q.y[1]")
    page.locator(".units-switch button:has-text('physical')").first.click()
    try:
        # the y axes read in physical units once the inspector has redrawn, and the data sit inside
        # every range (the ranges were the dimensionless ones before the fix)
        page.wait_for_function(f"() => {{ const p = window.__inspectorRanges(); return p && p.length === 4 && "
                               f"p.every({physical}) && p.every({in_view}); }}", timeout=60000, polling=100)
        plots = page.evaluate("() => window.__inspectorRanges()")
        assert _contained(plots), plots
        # physical forces are ~1e4 N: the ranges moved with the data, not only the labels
        assert max(abs(p["y"][1]) for p in plots) > 1e3
    finally:
        page.locator(".units-switch button:has-text('dimensionless')").first.click()
    page.wait_for_function(f"() => {{ const p = window.__inspectorRanges(); return p && p.length === 4 && "
                           f"!p.some({physical}) && p.every({in_view}); }}", timeout=60000, polling=100)
    assert page.errors == [], page.errors


def _inspector_point(page) -> str:
    """The inspector's bold line: 'ω/ωn 0.950 | up' (frequency and branch of the point shown)."""
    return " | ".join(page.locator(".inspector-text strong").all_inner_texts())


def test_clicking_a_spectrum_point_updates_the_inspector(notebook):
    frontend, page = notebook
    shown = spectrum_data(page, "fd_std")
    current = _inspector_point(page)
    # A point other than the one shown, clear of the other branch: the down point farthest from
    # the up branch at its frequency (hysteresis); where the branches coincide a click selects
    # the up branch (nearest_point's tie rule), so then the highest up point.
    pts = {(b, w): (v, t) for w, v, t, b in zip(shown["frequency"], shown["value"], shown["type"], shown["branch"])}
    gap = {w: abs(v - pts[("up", w)][0]) for (b, w), (v, t) in pts.items() if b == "down" and ("up", w) in pts}
    top = max(v for v, t in pts.values())
    branch = "down" if max(gap.values()) > 0.05 * top else "up"
    order = (lambda w: gap[w]) if branch == "down" else (lambda w: pts[("up", w)][0])
    w = max((w for (b, w) in pts if b == branch and f"ω/ωn {w:.3f} | {branch}" != current),
            key=order)
    v, t = pts[(branch, w)]
    page.evaluate("""() => { for (const doc of Bokeh.documents) { const f = doc.get_model_by_name('spectrum-fd_std');
        if (f) { Bokeh.index.find_one(f).el.scrollIntoView({block: 'center'}); return; } } }""")
    page.wait_for_function("""() => { for (const doc of Bokeh.documents) { const f = doc.get_model_by_name('spectrum-fd_std');
        if (f) { const r = Bokeh.index.find_one(f).el.getBoundingClientRect();
                 return r.top >= 0 && r.bottom <= window.innerHeight; } } return false; }""")
    page.mouse.click(*point_xy(page, "fd_std", w, v))
    page.locator(".inspector-text strong", has_text=f"ω/ωn {w:.3f}").first.wait_for(timeout=60000)
    # where both branches have the same point, the marker under the mouse may be either one
    same = ("down", w) in pts and abs(pts[("down", w)][0] - v) <= 1e-9 * max(1.0, abs(v))
    allowed = {f"ω/ωn {w:.3f} | {b}" for b in (("up", "down") if same else (branch,))}
    assert _inspector_point(page) in allowed
    # the impact type named is the one the spectrum's marker shows for that point
    assert page.locator(".inspector-text h3").first.inner_text().startswith(f"{t} — ")
    assert page.errors == [], page.errors


def test_csv_download_has_the_plotted_sweep(notebook, tmp_path):
    frontend, page = notebook
    shown = spectrum_data(page, "fd_std")
    with page.expect_download(timeout=60000) as info:
        page.locator("button:has-text('Download CSV')").first.click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    df = pd.read_csv(path)
    branch = np.array(shown["branch"])
    np.testing.assert_allclose(df[df.direction == "up"]["fd_std"], np.array(shown["value"])[branch == "up"])
    assert page.external == [], page.external
    assert page.errors == [], page.errors
