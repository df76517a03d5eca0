"""The bifurcation diagram (#18): the figure shared by the dashboard and the reports, the spectra's
marking of the kind of motion, and the dashboard tab in Chromium."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.reporting.bifurcation_figure import BifurcationFigure
from hypoid.reporting.spectrum_figure import marker_columns

from dashboard_browser import browser_page, chromium_path, only_local, served_dashboard, wait_for_spectra
from dashboard_browser import wait_until
from helpers import assert_self_contained

TP099 = hypoid.LoadCase.from_table(0.99)


@pytest.fixture(scope="module")
def result():
    return hypoid.sweep(TP099, hypoid.frequency_grid(1.70, 2.20, 0.01))


def test_diagram_shows_each_points_distinct_samples_and_m_dots_for_period_m(result):
    fig = BifurcationFigure()
    fig.update(result)
    shown = fig.plotted()
    ds = result.dataset
    for d in result.directions:
        b = ds.sel(direction=d)
        for i, w in enumerate(result.frequency):
            dots = np.sort(shown[d]["value"][shown[d]["frequency"] == w])
            np.testing.assert_array_equal(dots, np.unique(b.sample_p.values[i]))  # the engine's samples
            if int(b.converged[i]):
                assert dots.size == int(b.period[i]), (d, w)
    assert {1, 2} <= set(int(p) for p in ds.period.values.ravel())


def test_spectra_hover_carries_the_motion_and_the_exponent(result):
    cols = marker_columns(result, "fd_std")
    lam = np.concatenate([result.branch(d)["lyapunov"].values for d in result.directions])
    np.testing.assert_array_equal(np.asarray(cols["lyapunov"]), lam)
    assert set(cols["motion"]) >= {"periodic"}


def test_poincare_section_of_a_period_two_point_is_its_two_stroboscopic_points(result):
    b = result.branch("down")
    i = int(np.nonzero((b.period.values == 2) & (b.converged.values == 1))[0][0])
    w = float(result.frequency[i])
    pts = hypoid.poincare_section(TP099, w, x0=(float(b.end_p[i]), float(b.end_v[i])), points=60)
    assert pts.shape == (60, 2)
    distinct = np.unique(np.round(pts / (1e-6 * (1 + np.abs(pts).max())))).size
    assert distinct <= 4  # two (p, p') points: at most 2 distinct p and 2 distinct p' values
    orbit = np.stack([b.sample_p.values[i][-2:], b.sample_v.values[i][-2:]], axis=1)
    for x in pts[-2:]:  # the same orbit as the sweep's samples
        assert min(np.max(np.abs(x - o)) for o in orbit) < 1e-6 * (1 + np.abs(orbit).max())
    with pytest.raises(hypoid.ValidationError, match="points"):
        hypoid.poincare_section(TP099, w, points=0)


def test_case_report_has_the_diagram_offline(tmp_path):
    path = tmp_path / "r.html"
    hypoid.case_report(TP099, hypoid.frequency_grid(1.80, 2.00, 0.02), path=path)
    page = path.read_text()
    assert 'id="bifurcation"' in page and "bifurcation-diagram" in page
    assert_self_contained(page)


def test_hidden_tab_draws_only_when_shown_and_then_the_current_sweep():
    from hypoid.components.dashboard import Dashboard
    from hypoid.components.parameters import SweepParameters

    d = Dashboard(params=SweepParameters(tp=0.99, w_min=1.7, w_max=2.0, w_step=0.02), sync_url=False)
    view = d.bifurcation
    assert not view.shown  # the dashboard opens on the spectra
    first = view.plotted()["up"]["value"].copy()
    d.params.tp = 1.1  # a slider step: the hidden diagram is not redrawn
    np.testing.assert_array_equal(view.plotted()["up"]["value"], first)
    d.map_state.tab = "bifurcation"  # shown: it draws the sweep now on screen
    b = d.runner.run.result.branch("up")
    expected = np.concatenate([np.unique(b.sample_p.values[i]) for i in range(b.sizes["frequency"])])
    np.testing.assert_allclose(np.sort(view.plotted()["up"]["value"]), np.sort(expected))
    assert not np.array_equal(np.sort(first), np.sort(expected))
    d.params.tp = 1.2  # and follows every sweep while shown
    b = d.runner.run.result.branch("up")
    expected = np.concatenate([np.unique(b.sample_p.values[i]) for i in range(b.sizes["frequency"])])
    np.testing.assert_allclose(np.sort(view.plotted()["up"]["value"]), np.sort(expected))


@pytest.mark.ui
@pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium")
def test_dashboard_tab_draws_the_engines_samples_offline():
    pytest.importorskip("playwright")
    js = """() => { for (const doc of Bokeh.documents) { const m = doc.get_model_by_name('bifurcation-up');
                     if (!m) continue; const d = m.data instanceof Map ? Object.fromEntries(m.data) : m.data;
                     return {frequency: Array.from(d.frequency), value: Array.from(d.value)}; } return null; }"""
    with served_dashboard() as (url, sessions), browser_page() as page:
        external = only_local(page, url)
        page.goto(url, timeout=300_000)  # the first sweep of a session (minutes on a busy machine)
        wait_for_spectra(page, timeout=300)
        page.locator(".bk-tab:has-text('Bifurcation diagram')").click()
        shown = wait_until(lambda: (v := page.evaluate(js)) and len(v["value"]) > 0 and v, what="diagram data", timeout=120)
        res = sessions[-1].runner.run.result
        b = res.branch("up")
        expected = np.concatenate([np.unique(b.sample_p.values[i]) for i in range(res.frequency.size)])
        np.testing.assert_allclose(np.sort(shown["value"]), np.sort(expected))
        wait_until(lambda: page.locator(".bifurcation-view canvas").count() >= 2, what="diagram drawn")
        # the inspector's Poincaré section, on request, beside its phase plane
        page.locator(".bk-tab:has-text('Spectra')").click()
        page.locator(".poincare-button button").click()
        d = sessions[-1]
        (section,) = wait_until(lambda: (d.inspector.section,) if d.inspector.section is not None else None,
                                what="section", timeout=120)
        pt = res.point(d.selection.branch, d.selection.w)
        expected = hypoid.poincare_section(res.case, pt["frequency"], x0=(pt["end_p"], pt["end_v"]), points=300,
                                           settings=res.settings)
        np.testing.assert_array_equal(section, expected)
        # drawn in the page: the section figure's source holds the engine's points (dimensionless)
        js_section = """() => { for (const doc of Bokeh.documents) { const f = doc.get_model_by_name('time-section');
          if (!f) continue; const s = f.renderers[0].data_source;
          const d = s.data instanceof Map ? Object.fromEntries(s.data) : s.data;
          return [Array.from(d.x), Array.from(d.y)]; } return null; }"""
        drawn = wait_until(lambda: (v := page.evaluate(js_section)) and len(v[0]) == len(expected) and v,
                           what="section drawn", timeout=60)
        np.testing.assert_array_equal(np.c_[drawn[0], drawn[1]], expected)
        assert page.locator(".poincare-section canvas").count() >= 1
        assert page.errors == [] and external == []
