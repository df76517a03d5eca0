"""The dashboard in a real browser: Playwright on Debian's Chromium, served with
``pn.serve(..., threaded=True)``.  What a person sees is read from the page (Panel's shadow DOM
is pierced by Playwright's CSS locators) and from BokehJS's data sources (what the canvases draw)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dashboard_browser import (axis_label, browser_page, chromium_path, page_url, point_xy, served_dashboard,
                               slider_handle, spectrum_data, wait_for_spectra)
from dashboard_browser import wait_until as _wait

pytestmark = [pytest.mark.ui,
              pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")]
pytest.importorskip("playwright")


@pytest.fixture(scope="module")
def app():
    """One server and one browser page for the module (each costs seconds to start)."""
    with served_dashboard() as (url, sessions), browser_page() as page:
        page.goto(url)
        wait_for_spectra(page)
        yield url, sessions, page


def _session(sessions):
    assert len(sessions) >= 1
    return sessions[-1]


def test_page_loads_without_errors_and_shows_both_spectra(app):
    url, sessions, page = app
    d = _session(sessions)
    assert page.errors == []
    res = d.runner.run.result
    for var in ("fd_std", "fd_mean"):
        shown = spectrum_data(page, var)
        assert len(shown["value"]) == 2 * res.frequency.size
        branch = np.array(shown["branch"])
        np.testing.assert_allclose(np.array(shown["value"])[branch == "up"], res.branch("up")[var].values)
        assert set(shown["type"]) >= {"N1", "S1", "D"}  # Tp 2.01 has impacts near resonance
    assert page.locator("canvas").count() >= 4  # two canvases per Bokeh plot
    assert "Jumps expected" in page.locator(".verdict-text h3").first.inner_text()
    # every figure draws on a 2-D canvas: HoloViews' default, WebGL, copied its buffer into the
    # page on each repaint at ~1.5 s of CPU per slider step for the inspector's four figures here
    backends = page.evaluate("""() => {
      const out = [];
      for (const doc of Bokeh.documents)
        for (const m of doc.all_models)
          if (m.properties && 'output_backend' in m.properties) out.push(m.output_backend);
      return out;
    }""")
    assert len(backends) >= 6, backends  # the two spectra and the inspector's four plots
    assert set(backends) == {"canvas"}, backends


#: JS: record the models each patch message from the server changes (ids per message).
JS_RECORD_PATCHES = """() => {
  const doc = Bokeh.documents.find((d) => d.get_model_by_name('markers-fd_std'));
  window.__patches = [];
  if (!doc.__recording) {
    doc.__recording = true;
    const apply = doc.apply_json_patch.bind(doc);
    doc.apply_json_patch = (patch, buffers) => {
      window.__patches.push(patch.events.map((e) => e.model ? e.model.id : null));
      return apply(patch, buffers);
    };
  }
  return ['fd_std', 'fd_mean'].map((v) => doc.get_model_by_name('markers-' + v).id);
}"""


def test_moving_the_tp_slider_changes_the_plotted_data(app):
    url, sessions, page = app
    d = _session(sessions)
    before = spectrum_data(page, "fd_std")["value"]
    markers = page.evaluate(JS_RECORD_PATCHES)
    handle = slider_handle(page, "tp-slider")
    box = handle.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 45, y, steps=6)
    page.mouse.up()
    after = _wait(lambda: (v := spectrum_data(page, "fd_std")["value"]) != before and v, what="new spectra")
    assert d.params.tp > 2.01
    _wait(lambda: d.runner.run.key[0] == d.params.tp and not d.runner.busy, what="run of the new load")
    after = _wait(lambda: (v := spectrum_data(page, "fd_std")["value"]) and
                  np.allclose(np.array(v)[np.array(spectrum_data(page, "fd_std")["branch"]) == "up"],
                              d.runner.run.result.branch("up")["fd_std"].values) and v, what="plotted = new sweep")
    assert not np.allclose(before, after)
    # both spectra's new data came in one message (one repaint; Bokeh's own release of a hold
    # sends one message per model, and the page painted in between)
    carrying = [ids for ids in page.evaluate("() => window.__patches") if set(markers) & set(ids)]
    assert carrying and all(set(markers) <= set(ids) for ids in carrying), carrying
    # the URL follows the parameters (once the page has painted the spectra)
    _wait(lambda: f"tp={d.params.tp:g}"[:6] in page_url(page), what="the URL of the new load")
    assert page.errors == []


#: JS: record, in the order the page gets them, every patch from the server (as [time, [model
#: type, name, attr, id, new value if a number] per event]) and the page's own report that it painted the spectra (see
#: components/paint.py); returns the ids of the data sources of
#: the inspector's time-history figure.
JS_RECORD_ORDER = """() => {
  const doc = Bokeh.documents.find((d) => d.get_model_by_name('markers-fd_mean'));
  window.__order = [];
  if (!doc.__ordering) {
    doc.__ordering = true;
    const apply = doc.apply_json_patch.bind(doc);
    doc.apply_json_patch = (patch, buffers) => {
      const events = patch.events.map((e) => {
        const m = e.model ? doc.get_model_by_id(e.model.id) : null;
        return [m ? m.type : null, m ? m.name : null, e.attr || null, m ? m.id : null,
                typeof e.new === 'number' ? e.new : null];
      });
      window.__order.push([performance.now(), events]);
      return apply(patch, buffers);
    };
    const report = doc.get_model_by_name('paint-report-markers-fd_mean');
    report.properties.painted.change.connect(() => window.__order.push([performance.now(), 'painted']));
  }
  return doc.get_model_by_name('time-p').renderers.map((r) => r.data_source.id);
}"""


def test_what_follows_a_sweep_reaches_the_page_after_it_painted_the_spectra(app):
    """A load step: the page gets the new spectra, paints them and says so; only then do the
    URL, the stiffness sliders that follow the load and the inspector's time history arrive
    (sent earlier they compete with the sweep and the paint), and the jumps are located."""
    url, sessions, page = app
    d = _session(sessions)
    time_sources = page.evaluate(JS_RECORD_ORDER)
    (k_amp, _), = d.controls.harmonics["k"]._sliders
    before = (d.params.tp, k_amp.value)
    slider_handle(page, "tp-slider").focus()
    page.keyboard.press("ArrowRight")
    _wait(lambda: d.params.tp != before[0] and d.runner.run.key[0] == d.params.tp and d.runner.jumps is not None
          and d.inspector.sim is not None and d.inspector.sim.w == pytest.approx(d.selection.w)
          and f"tp={d.params.tp:g}" in page_url(page), what="the step's sweep, jumps, inspector and URL")
    assert k_amp.value == pytest.approx(d.params.k_a[0]) and k_amp.value != pytest.approx(before[1])
    order = _wait(lambda: (o := page.evaluate("() => window.__order")) and any(
        any(e[3] in time_sources for e in ev) for _, ev in o if ev != "painted") and o, what="the inspector's patch")

    def first(match):
        return next(i for i, (_, ev) in enumerate(order) if ev != "painted" and any(match(*e) for e in ev))

    k_new = d.params.k_a[0]
    spectra = first(lambda type_, name, attr, id_, new: name == "markers-fd_mean" and attr == "data")
    painted = next(i for i, (_, ev) in enumerate(order) if ev == "painted")
    url_patch = first(lambda type_, name, attr, id_, new: type_.endswith("Location") and attr == "search")
    k_patch = first(lambda type_, name, attr, id_, new: attr == "value" and new == pytest.approx(k_new))
    inspector = first(lambda type_, name, attr, id_, new: id_ in time_sources)
    assert spectra < painted < min(url_patch, k_patch, inspector), order
    assert page.errors == []


def test_clicking_a_spectrum_point_updates_the_inspector(app):
    url, sessions, page = app
    d = _session(sessions)
    res = d.runner.run.result
    # a point on the down branch whose impact type differs from the inspector's current one
    current = d.inspector.sim.impact
    shown = spectrum_data(page, "fd_std")
    up = {w: v for w, v, b in zip(shown["frequency"], shown["value"], shown["branch"]) if b == "up"}
    span = max(shown["value"]) - min(shown["value"])
    # only where the two branches differ does a click name the down branch: where both sit on the
    # same orbit their markers overlap and the nearest point is the up one (the rule of
    # spectra.nearest_point), as the notebook test chooses too
    down = [(w, v, t) for w, v, t, b in zip(shown["frequency"], shown["value"], shown["type"], shown["branch"])
            if b == "down" and abs(v - up[w]) > 0.05 * span]
    assert down, f"the sweep at Tp {d.params.tp} shows a hysteresis"
    impacting = [c for c in down if c[2] in ("D", "S1", "S2")]
    # a click can be lost inside a full run (seen on a clear hysteresis point; cause not found):
    # then the next candidate.  A type other than the inspector's current one first, so the text
    # visibly changes (at some loads every such down point has the current one's type)
    candidates = sorted(impacting or down, key=lambda c: (c[2] == current.name, -c[1]))[:3]
    for attempt, (w, v, t) in enumerate(candidates):
        page.mouse.click(*point_xy(page, "fd_std", w, v))
        try:
            _wait(lambda: (d.selection.branch, d.selection.w) == ("down", w), timeout=30.0,
                  what=f"selection of the down point at w {w} (before the click: {d.selection.branch} {d.selection.w})")
            break
        except AssertionError:
            if attempt == len(candidates) - 1:
                raise
    _wait(lambda: d.inspector.sim is not None and d.inspector.sim.w == pytest.approx(w), what="the new point's time history")
    text = _wait(lambda: (s := page.locator(".inspector-text h3").first.inner_text()) and s.startswith(t) and s,
                 what="inspector text")
    assert text.startswith(f"{t} — ")
    assert res.point("down", w)["impact_type"].name == t == d.inspector.sim.impact.name
    assert page.errors == []


def test_downloads_yield_valid_files(app, tmp_path):
    url, sessions, page = app
    d = _session(sessions)
    res = d.runner.run.result
    with page.expect_download() as info:
        page.locator("button:has-text('Download CSV')").click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    df = pd.read_csv(path)
    assert path.suffix == ".csv" and len(df) == 2 * res.frequency.size
    np.testing.assert_allclose(df[df.direction == "up"]["fd_std"], res.branch("up")["fd_std"].values)
    with page.expect_download() as info:
        page.locator("button:has-text('Download netCDF')").click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        assert ds["fd_std"].shape == (2, res.frequency.size)
        assert float(ds.attrs["tp"]) == pytest.approx(d.params.tp)
    assert page.errors == []


def test_shared_url_restores_the_view(app):
    url, sessions, page = app
    page.goto(url + "?tp=2.81&zeta=0.08&w=1.2&branch=down")
    wait_for_spectra(page)
    d = _session(sessions)
    assert (d.params.tp, d.params.zeta, d.selection.branch, d.selection.w) == (2.81, 0.08, "down", 1.2)
    assert d.runner.run.key[:2] == (2.81, 0.08)
    shown = spectrum_data(page, "fd_std")
    np.testing.assert_allclose(np.array(shown["value"])[np.array(shown["branch"]) == "down"],
                               d.runner.run.result.branch("down")["fd_std"].values)
    assert page.errors == []


def test_gallery_tab_shows_each_impact_type_of_the_sweep(app):
    url, sessions, page = app
    page.goto(url)
    wait_for_spectra(page)
    d = _session(sessions)
    res = d.runner.run.result
    present = sorted({t.name for b in res.directions for t in res.impacts(b)} - {"UNKNOWN"})
    page.locator(".bk-tab:has-text('Impact gallery')").click()
    titles = _wait(lambda: [t for t in (page.locator(".markdown p strong").all_inner_texts()) if " — ω/ωn " in t]
                   or None, what="gallery titles")
    assert sorted(t.split(" — ")[0] for t in titles) == present
    _wait(lambda: page.locator("canvas").count() >= 4 * len(present), what="gallery plots")
    page.locator(".bk-tab:has-text('Spectra')").click()
    assert page.errors == []


def test_bad_url_parameters_show_a_message_not_a_traceback(app):
    url, sessions, page = app
    page.goto(url + "?tp=9&zeta=0.04")
    wait_for_spectra(page)
    d = _session(sessions)
    assert d.params.tp == 2.01  # the default view, not a broken one
    warning = page.locator(".alert-warning p").first.inner_text()
    assert "not applied" in warning and "tp" in warning
    assert "Traceback" not in warning
    assert page.errors == []


def test_units_switch_relabels_and_rescales_the_spectra(app):
    url, sessions, page = app
    page.goto(url)
    wait_for_spectra(page)
    d = _session(sessions)
    run = d.runner.run
    assert axis_label(page, "fd_std") == "ω/ωn (–)"
    page.locator(".units-switch button:has-text('physical')").click()
    _wait(lambda: axis_label(page, "fd_std") == "mesh frequency (Hz)", what="the physical frequency axis")
    assert axis_label(page, "fd_mean", "y") == "Fd mean (N)"
    ref = run.result.to_physical(d.display.pair)
    shown = _wait(lambda: (s := spectrum_data(page, "fd_std")) and s["frequency"][0] > 100 and s, what="data in Hz")
    up = np.array(shown["branch"]) == "up"
    np.testing.assert_allclose(np.array(shown["frequency"])[up], ref["mesh_hz"].values, rtol=1e-9)
    np.testing.assert_allclose(np.array(shown["value"])[up], ref["fd_std_N"].sel(direction="up").values, rtol=1e-9)
    assert d.runner.run is run  # the switch ran no sweep
    # the page's own location (Playwright's page.url can miss a history.replaceState)
    _wait(lambda: "units=physical" in page.evaluate("() => location.href"), what="the units in the URL")
    page.locator(".units-switch button:has-text('dimensionless')").click()
    _wait(lambda: axis_label(page, "fd_std") == "ω/ωn (–)", what="the dimensionless axis again")
    # a shared link opens in its units, with its gear pair
    page.goto(url + "?units=physical&kmm=4e8")
    wait_for_spectra(page)
    d = _session(sessions)
    _wait(lambda: axis_label(page, "fd_std") == "mesh frequency (Hz)", what="physical axes from the URL")
    assert d.display.pair.kmm == 4e8 and d.display.current.force.scale == 4e8 * 50e-6
    assert page.errors == []
    page.goto(url)  # leave the page as found
    wait_for_spectra(page)
