"""The "Operating map" tab in Chromium (#17): renders offline without errors, coarse then refined,
cells equal independent sweeps (read back from BokehJS), a click moves the load and the inspector,
the units switch rescales, a parameter change mid-refinement leaves no stale row, a refused map
keeps the last one, and the tab's netCDF is the map shown.

One server and one page for the module; a narrow frequency grid in the URL keeps rows fast."""
from __future__ import annotations

from urllib.parse import urlparse

import numpy as np
import pytest
import xarray as xr

import hypoid
from dashboard_browser import (CHROMIUM_ARGS, chromium_path, map_data, map_xy, page_url, served_dashboard,
                               wait_for_map, wait_until)
from hypoid.reporting import plots

pytestmark = [pytest.mark.ui,
              pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")]
pytest.importorskip("playwright")

GRID = {"w_min": 0.7, "w_max": 1.3, "w_step": 0.02}
QUERY = "?tab=map&" + "&".join(f"{k}={v}" for k, v in GRID.items())
COLOR = {t.name: plots.IMPACT_COLORS[t] for t in hypoid.ImpactType}


@pytest.fixture(scope="module")
def app(browser):
    with served_dashboard() as (url, sessions):
        page = browser.new_page(viewport={"width": 1500, "height": 1200}, accept_downloads=True)
        page.errors, page.external = [], []
        here = urlparse(url).netloc

        def route(r):
            if urlparse(r.request.url).netloc in (here, "") or r.request.url.startswith(("data:", "blob:")):
                return r.continue_()
            page.external.append(r.request.url)
            return r.abort()

        page.route("**/*", route)
        page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: page.errors.append(str(e)))
        statuses = []
        page.goto(url + QUERY, timeout=240_000)  # a fresh process loads the kernels first (~1 min when loaded)
        d = wait_until(lambda: sessions and sessions[-1], "the session")
        d.map_runner.param.watch(lambda e: statuses.append(e.new), ["status"])
        yield page, d, statuses


#: JS: record the distinct loads of the map's cells at every data change (window.__mapLoads).
JS_RECORD_LOADS = """() => {
  window.__mapLoads = [];
  for (const doc of Bokeh.documents) {
    const src = doc.get_model_by_name('map-cells');
    if (!src) continue;
    src.connect(src.properties.data.change, () => {
      const d = src.data instanceof Map ? Object.fromEntries(src.data) : src.data;
      window.__mapLoads.push(Array.from(new Set(Array.from(d.tp))));
    });
  }
}"""


def _sweep(tp, zeta):
    return hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=zeta), hypoid.frequency_grid(**GRID))


def _worst_colors(r) -> list:
    """The colour of each frequency in the "worst of both" view, from a sweep: the more severe
    branch's impact type (up on a tie), grey where that branch's point did not converge."""
    imp, st = r.dataset["impact"].values, r.dataset["status"].values
    k = (imp[1] > imp[0]).astype(int)
    pick = lambda a: a[k, np.arange(a.shape[1])]  # noqa: E731
    return [COLOR[hypoid.ImpactType(int(c)).name] if s == 0 else "#616161" for c, s in zip(pick(imp), pick(st))]


def _on_server(d, fn):
    """Run ``fn`` on the session's event loop (as a widget change would)."""
    d.map_view.map.figure.document.add_next_tick_callback(fn)


def test_tab_renders_coarse_then_refines_without_errors_or_external_requests(app):
    page, d, statuses = app
    wait_until(lambda: (m := map_data(page)) and len(m["tp"]) > 0, "a map in the page", timeout=240)
    assert "tab=map" in page_url(page) and d.tabs.active == 1  # the URL opened the tab
    page.evaluate(JS_RECORD_LOADS)  # every load grid the page's cells receive from now on
    _on_server(d, lambda: setattr(d.params, "zeta", 0.045))  # a new map: coarse first, then refined
    wait_until(lambda: (m := map_data(page)) and "ζ 0.045" in m["title"] and len(set(m["tp"])) == 48,
               "the refined map at zeta 0.045", timeout=240)
    grids = page.evaluate("() => window.__mapLoads")
    sizes = [len(g) for g in grids]
    assert sizes[-3:] == [12, 24, 48], sizes  # coarse first, then the two refinements
    assert set(grids[-3]) < set(grids[-2]) < set(grids[-1])  # each keeps the rows it had
    assert any("rows" in s and "/12" in s for s in statuses) and any("/48" in s for s in statuses)
    wait_until(lambda: "48 loads" in map_data(page)["title"], "the refined map's title")
    assert "this machine" in map_data(page)["title"]
    assert page.errors == [] and page.external == []


def test_cells_colours_equal_independent_sweeps(app):
    page, d, _ = app
    m = wait_for_map(page, 48)
    tp = np.array(m["tp"])
    for load in sorted(set(m["tp"]))[::23]:  # first, middle, last load
        r = _sweep(load, float(d.map_runner.dataset["zeta"]))
        ref = r.dataset["impact"].values
        rows = tp == load
        assert np.allclose(np.array(m["w"])[rows], hypoid.frequency_grid(**GRID))
        assert _worst_colors(r) == list(np.array(m["colors"])[rows])
        assert list(np.array(m["type_up"])[rows]) == [hypoid.ImpactType(int(c)).name for c in ref[0]]
        assert list(np.array(m["type_down"])[rows]) == [hypoid.ImpactType(int(c)).name for c in ref[1]]
    assert "D" in {lab.split(":")[0] for lab in m["label"]}  # double-sided impacts near resonance


def test_clicking_a_cell_moves_the_load_and_the_inspector(app):
    page, d, _ = app
    m = wait_for_map(page, 48)
    # a double-sided cell of the down branch at another load than the current one
    k = next(i for i in range(len(m["tp"])) if m["type_down"][i] == "D" and m["type_up"][i] != "D"
             and abs(m["tp"][i] - d.params.tp) > 0.05)
    _on_server(d, lambda: setattr(d.map_state, "view", "down"))
    wait_until(lambda: map_data(page)["colors"][k] == COLOR["D"], "the down-sweep view")
    page.mouse.click(*map_xy(page, m["x"][k], m["y"][k]))
    wait_until(lambda: abs(d.params.tp - m["tp"][k]) < 1e-6, "the load of the clicked cell")
    assert d.selection.branch == "down" and abs(d.selection.w - m["w"][k]) < 1e-9
    wait_until(lambda: d.runner.run and d.runner.run.key[0] == d.params.tp and d.inspector.sim is not None
               and d.inspector.sim.impact.name == "D", "the inspector at the clicked point")
    assert page.errors == []


def test_units_switch_relabels_and_rescales(app):
    page, d, _ = app
    before = wait_for_map(page, 48)
    page.locator(".units-switch button:has-text('physical')").first.click()

    def rescaled():
        # the page as the server drew it in the units it holds now: labels and cells both physical
        # (in full runs the labels were once read before the cells; the page gets there)
        m, units = map_data(page), d.display.current
        return (m and "N·m" in m["ylabel"] and len(m["x"]) == len(before["x"])
                and np.allclose(m["x"], np.array(before["x"]) * units.frequency.scale, rtol=1e-12)
                and (m, units))

    try:
        after, units = wait_until(rescaled, "physical axes and cells")
        assert "Hz" in after["xlabel"] and units.frequency.scale != 1.0
        np.testing.assert_allclose(after["x"], np.array(before["x"]) * units.frequency.scale, rtol=1e-12)
        np.testing.assert_allclose(after["y"], np.array(before["tp"]) * units.load.scale, rtol=1e-12)
    finally:
        page.locator(".units-switch button:has-text('dimensionless')").first.click()
        wait_until(lambda: "Tp" in map_data(page)["ylabel"], "dimensionless axes")


#: JS: make the map's tool named ``name`` ('Box Zoom', 'Pan') the active drag tool (what a click
#: on its toolbar button does); with ``reset``, first what the reset tool does (the whole map).
JS_MAP_TOOL = """([name, reset]) => {
  for (const doc of Bokeh.documents) {
    const fig = doc.get_model_by_name('operating-map');
    if (!fig) continue;
    if (reset) Bokeh.index.find_one(fig).reset();
    const tool = fig.toolbar.tools.find((t) => t.tool_name === name);
    tool.active = true;
    return tool.active;
  }
  return null;
}"""


def test_units_switch_after_a_zoom_rescales_the_view(app):
    """Zoom with the box-zoom tool, switch to physical units and back: the view range follows
    the conversion (the same cells stay in view) instead of keeping the old numbers."""
    page, d, _ = app
    # the whole map first, boundary curves included: their arrival redraws the map and re-lays out
    # the tab (the map moves ~13 px); with the drag made before it, the zoom was missing in about
    # one run in three
    wait_until(lambda: (m := wait_for_map(page, 48)) and "exact boundary overlaid" in m["title"], "the boundary overlay")
    fig = d.map_view.map.figure
    view = lambda: map_data(page)["view"]  # noqa: E731  (x start, x end, y start, y end in axis units)
    assert page.evaluate(JS_MAP_TOOL, ["Box Zoom", False])
    a, b = map_xy(page, 0.9, 1.6), map_xy(page, 1.1, 2.6)
    page.mouse.move(*a)
    page.mouse.down()
    page.mouse.move(*b, steps=8)
    page.mouse.up()
    zoomed = wait_until(lambda: (v := view()) and abs(v[0] - 0.9) < 0.02 and abs(v[3] - 2.6) < 0.05 and v, "the zoom")
    # the server has the user's view (as after any zoom) before the switch
    wait_until(lambda: [fig.x_range.start, fig.x_range.end, fig.y_range.start, fig.y_range.end] == zoomed,
               "the zoomed range on the server")
    page.locator(".units-switch button:has-text('physical')").first.click()
    try:
        wait_until(lambda: "N·m" in map_data(page)["ylabel"], "physical axes")
        units = d.display.current
        fs, ls = units.frequency.scale, units.load.scale
        physical = wait_until(lambda: (v := view()) and v != zoomed and v, "the view in physical units")
        np.testing.assert_allclose(physical, [zoomed[0] * fs, zoomed[1] * fs, zoomed[2] * ls, zoomed[3] * ls],
                                   rtol=1e-12)
    finally:
        page.locator(".units-switch button:has-text('dimensionless')").first.click()
    wait_until(lambda: "Tp" in map_data(page)["ylabel"], "dimensionless axes")
    back = wait_until(lambda: (v := view()) and v != physical and v, "the view in dimensionless units")
    np.testing.assert_allclose(back, zoomed, rtol=1e-12)
    assert page.evaluate(JS_MAP_TOOL, ["Pan", True])
    wait_until(lambda: (v := view()) and v[0] < 0.7, "the reset view")
    assert page.errors == [] and page.external == []


def test_a_parameter_change_during_refinement_leaves_no_stale_row(app):
    page, d, _ = app
    _on_server(d, lambda: setattr(d.params, "zeta", 0.05))
    wait_until(lambda: d.map_runner.dataset is not None and float(d.map_runner.dataset["zeta"]) == 0.05,
               "the first map at zeta 0.05")
    _on_server(d, lambda: setattr(d.params, "zeta", 0.06))  # while 0.05 refines
    wait_until(lambda: float(d.map_runner.dataset["zeta"]) == 0.06 and d.map_runner.dataset.sizes["tp"] == 48,
               "the refined map at 0.06", timeout=240)
    m = wait_until(lambda: (m := wait_for_map(page, 48)) and "ζ 0.06" in m["title"] and m, "the page at 0.06")
    tp = np.array(m["tp"])
    for load in sorted(set(m["tp"]))[::16]:
        assert _worst_colors(_sweep(load, zeta=0.06)) == list(np.array(m["colors"])[tp == load])
    assert page.errors == []


def test_refused_map_keeps_the_last_and_the_netcdf_is_the_map_shown(app, tmp_path):
    page, d, _ = app
    before = wait_for_map(page, 48)
    with page.expect_download() as info:
        page.locator(".map-download button").first.click()
    path = tmp_path / "map.nc"
    info.value.save_as(path)
    with xr.open_dataset(path, engine="netcdf4") as ds:
        np.testing.assert_array_equal(ds["impact"].values, d.map_runner.dataset["impact"].values)
        assert float(ds["zeta"]) == float(d.map_runner.dataset["zeta"])
    from hypoid.components import compute

    old = compute.MAX_WORK
    compute.MAX_WORK = 1_000  # a map of 12 loads is far above 48 x 1,000 points x periods
    try:
        _on_server(d, lambda: setattr(d.params, "zeta", 0.07))
        wait_until(lambda: d.map_runner.error.startswith("Map refused"), "the refusal")
        wait_until(lambda: page.get_by_text("Map refused").first.is_visible(), "the refusal in the page")
        assert map_data(page)["label"] == before["label"]  # the last map stays
    finally:
        compute.MAX_WORK = old
    assert page.errors == [] and page.external == []
