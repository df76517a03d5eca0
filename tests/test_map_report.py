"""The operating map in ``hypoid report`` (#17): in the page, offline (Chromium from file://, no
request to anything else, no console error), its cells equal an independent sweep, with the exact
boundary curves and the case's load line."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from helpers import assert_self_contained, embedded_json, observed_page
from hypoid.cli.main import main
from hypoid.reporting import plots

W = ["--w-min", "0.7", "--w-max", "1.2", "--w-step", "0.02"]

JS = """() => {
  const doc = Bokeh.documents[0];
  const get = (n) => { const m = doc.get_model_by_name(n); if (!m) return null;
                       const d = m.data instanceof Map ? Object.fromEntries(m.data) : m.data;
                       const o = {}; for (const k of Object.keys(d)) o[k] = Array.from(d[k]); return o; };
  const view = Bokeh.index.find_one(doc.get_model_by_name('operating-map'));
  return {cells: get('map-cells'), load: get('map-load'), fold: get('map-fold'), cusps: get('map-cusps'),
          critical: get('map-critical'), drawn: !!(view && view.canvas_view)};
}"""


@pytest.mark.ui
def test_case_report_has_the_operating_map_offline(tmp_path, browser):
    out = tmp_path / "r.html"
    assert main(["report", "--load", "2.01", *W, "--map-loads", "5", "--output", str(out)]) == 0
    page_text = out.read_text(encoding="utf-8")
    assert_self_contained(page_text)
    data = embedded_json(page_text, "hypoid-report")["operating_map"]
    assert len(data["loads"]) == 5 and data["frequencies"] == 26
    assert 2.7 < data["critical_load"] < 2.73  # the exact Tp* at zeta 0.04

    page = observed_page(browser)
    page.goto(out.as_uri())
    page.wait_for_function("() => window.Bokeh && Bokeh.documents.length === 1 && "
                           "Bokeh.documents[0].get_model_by_name('map-cells')", timeout=60000)
    shown = page.evaluate(JS)
    page.close()
    assert page.errors == [] and all(u.startswith(("file://", "data:")) for u in page.requests), \
        (page.errors, page.requests)
    assert shown["drawn"] and len(shown["cells"]["x"]) == 5 * 26
    assert shown["load"]["y"] == [2.01, 2.01]
    assert shown["fold"]["xs"] and len(shown["cusps"]["x"]) >= 1 and shown["critical"]["y"][0] == data["critical_load"]
    # one row of cells against a sweep computed here
    tp = np.array(shown["cells"]["tp"])
    load = sorted(set(shown["cells"]["tp"]))[2]
    r = hypoid.sweep(hypoid.LoadCase.from_table(load), hypoid.frequency_grid(0.7, 1.2, 0.02))
    worst = [plots.impact_label(hypoid.ImpactType(int(c))) for c in r.dataset["impact"].values.max(axis=0)]
    labels = np.array(shown["cells"]["label"])[tp == load]
    st = r.dataset["status"].values.max(axis=0)
    assert [lab for lab, s in zip(labels, st) if s == 0] == [lab for lab, s in zip(worst, st) if s == 0]


def test_the_dashboards_exported_report_holds_the_map_it_shows(dashboard):
    d = dashboard
    d.params.param.update(w_min=0.9, w_max=1.0, w_step=0.05)
    assert d.downloads._shown_map(d.runner.run) is False  # the tab was never opened: no map
    d.map_state.tab = "map"  # inline here: 12, 24, 48 loads, then the curves
    page = d.downloads._report().getvalue().decode("utf-8")
    data = embedded_json(page, "hypoid-report")["operating_map"]
    assert data["loads"] == [float(x) for x in d.map_runner.dataset["tp"].values] and len(data["loads"]) == 48
    assert data["critical_load"] == d.map_runner.dataset.attrs["critical_load"]
    d.params.zeta = 0.05  # a new map for the new damping, then exported with it
    assert float(d.downloads._shown_map(d.runner.run)["zeta"]) == 0.05
