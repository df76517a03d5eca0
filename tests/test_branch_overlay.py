"""The periodic-orbit overlay of the spectra (issue 6): computed on request only, the branches of
the current case drawn stable solid / unstable dashed with the bifurcations marked.

Without a browser (as tests/test_components.py) except the last test (Playwright, ``ui``)."""
from __future__ import annotations

import threading

import numpy as np
import panel as pn
import pytest

import hypoid
from hypoid.analysis.continuation import compute_branches

from hypoid.components import branches as branches_mod
from hypoid.components.dashboard import Dashboard
from hypoid.components.text import markdown_literal
from hypoid.components.parameters import SweepParameters, case_from_key

W_MIN, W_MAX = 0.8, 1.1
#: Tp 2.01, zeta 0.04 over 0.8..1.1: one S-shaped branch with these two folds (hypoid branches).
FOLDS_2_01 = (0.885141, 0.930983)
VARS = ("fd_std", "fd_mean")


@pytest.fixture(autouse=True)
def _reset_panel_state():
    yield
    pn.state.reset()


@pytest.fixture
def dash():
    return Dashboard(params=SweepParameters(w_min=W_MIN, w_max=W_MAX), sync_url=False)


def _orbits(d, var="fd_std"):
    return d.spectra.figures[var].plotted_orbits()


def _reference(d):
    """compute_branches called directly for the dashboard's current case and range."""
    key = d.runner.run.key
    return compute_branches(case_from_key(key), key[3], key[4],
                            seed_step=branches_mod.seed_step(key[3], key[4], key[5]),
                            max_period=branches_mod.MAX_PERIOD)


def _count_calls(monkeypatch):
    calls = []
    real = branches_mod.cached_branches

    def counting(key, progress=None):
        calls.append(key)
        return real(key, progress)

    monkeypatch.setattr(branches_mod, "cached_branches", counting)
    return calls


def test_off_by_default_nothing_is_computed(dash, monkeypatch):
    calls = _count_calls(monkeypatch)
    assert dash.spectra.orbits.enabled is False
    dash.params.tp = 2.05  # a new sweep while off
    assert dash.runner.run.key[0] == 2.05
    assert calls == [] and dash.spectra.orbits.branches is None
    for var in VARS:
        o = _orbits(dash, var)
        assert o["stable"]["xs"] == [] and o["unstable"]["xs"] == [] and o["bifurcations"]["w"].size == 0
        assert o["legend"] == [False, False, False]  # no empty legend entries
    assert dash.spectra.orbits_status.object == ""


def test_toggle_on_overlays_branches_with_folds_at_the_continuation(dash):
    dash.spectra.orbits_toggle.value = True  # the widget drives the runner
    orbits = dash.spectra.orbits
    assert orbits.enabled and not orbits.busy and orbits.error == ""
    assert orbits.branches is not None
    ref = _reference(dash)
    ref_df, ref_bif = ref.to_dataframe(), ref.bifurcation_frame()
    assert "1 branch," in orbits.status and "2 folds" in orbits.status
    for var in VARS:
        o = _orbits(dash, var)
        fig = dash.spectra.figures[var]
        # an unstable (dashed) run between two stable (solid) ones: the S-shaped branch
        assert len(o["unstable"]["xs"]) == 1 and len(o["stable"]["xs"]) == 2
        assert fig.orbit_renderers["unstable"].glyph.line_dash == "dashed"
        assert fig.orbit_renderers["stable"].glyph.line_dash in ("solid", [])
        # the dashed polyline runs over exactly the unstable orbits (plus the joining end point)
        pts = o["points"]
        unstable = pts["stability"] == "unstable"
        assert unstable.sum() == (~ref_df["stable"]).sum() > 0
        np.testing.assert_array_equal(o["unstable"]["xs"][0][:-1], pts["w"][unstable])
        np.testing.assert_array_equal(o["unstable"]["ys"][0][:-1], pts["value"][unstable])
        # every orbit of the continuation is drawn, on the right curve
        np.testing.assert_array_equal(pts["w"], ref_df["w"].to_numpy())
        np.testing.assert_array_equal(pts["value"], ref_df[var].to_numpy())
        np.testing.assert_allclose(pts["mu_max"][unstable], ref_df["mu_max"][~ref_df["stable"]])
        assert np.all(pts["mu_max"][unstable] > 1.0) and np.all(pts["mu_max"][~unstable] < 1.0)
        # fold markers at the located folds of compute_branches
        b = o["bifurcations"]
        assert list(b["type"]) == ["fold", "fold"] == list(ref_bif["type"])
        np.testing.assert_allclose(b["w"], ref_bif["w"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(b["value"], ref_bif[var], rtol=0, atol=1e-12)
        np.testing.assert_allclose(b["w"], FOLDS_2_01, atol=2e-6)
        assert fig.bifurcation_source.data["label"][0].startswith("fold")
        assert o["legend"] == [True, True, True]


def test_folds_bracket_the_located_jumps(dash):
    dash.spectra.orbits.enabled = True
    folds = np.sort(_orbits(dash)["bifurcations"]["w"])
    located = sorted(j.w_located for j in dash.runner.jumps.jumps)
    assert len(located) == 2
    for w, f in zip(located, folds):
        assert abs(w - f) < 2e-3  # the sweep's refined jump vs the located fold


def test_stable_overlay_points_are_the_sweeps_steady_states(dash):
    """Each stable orbit drawn is what the sweep converges to at its frequency (the up or the
    down sweep), to 1e-6 relative; and where the orbit sits on the dashboard's grid, it is
    the plotted sweep value."""
    dash.spectra.orbits.enabled = True
    case = case_from_key(dash.runner.run.key)
    res = dash.runner.run.result
    for var in VARS:
        pts = _orbits(dash, var)["points"]
        stable = pts["stability"] == "stable"
        w, v = pts["w"][stable], pts["value"][stable]
        sw = hypoid.sweep(case, w, direction="both")  # the engine's sweep at these frequencies
        i = np.searchsorted(sw.frequency, w)
        np.testing.assert_allclose(sw.frequency[i], w, rtol=0, atol=1e-15)
        rel_up = np.abs(sw.branch("up")[var].values[i] - v) / np.abs(v)
        rel_down = np.abs(sw.branch("down")[var].values[i] - v) / np.abs(v)
        assert np.all(np.minimum(rel_up, rel_down) < 1e-6)
        # both coexisting stable responses are on the overlay (the two sides of the fold interval)
        assert (rel_up < 1e-6).sum() > 10 and (rel_down < 1e-6).sum() > 10
        assert np.any(rel_up > 1e-2) and np.any(rel_down > 1e-2)
        on_grid = np.flatnonzero(np.isclose(w[:, None], res.frequency[None, :], rtol=0, atol=1e-12).any(axis=1))
        assert on_grid.size >= 1
        for k in on_grid:
            shown = dash.spectra.plotted(var)["markers"]
            at = np.isclose(shown["frequency"], w[k], rtol=0, atol=1e-12)
            assert np.min(np.abs(shown["value"][at] - v[k])) <= 1e-6 * abs(v[k])


def test_toggle_off_clears_and_tp_change_recomputes(dash, monkeypatch):
    calls = _count_calls(monkeypatch)
    dash.spectra.orbits.enabled = True
    first = np.sort(_orbits(dash)["bifurcations"]["w"])
    assert len(calls) == 1
    dash.params.tp = 2.05  # a new case while on: new sweep, then new branches
    assert len(calls) == 2 and calls[-1][0] == 2.05
    assert dash.spectra.orbits.key == branches_mod.branch_key(dash.runner.run.key)
    ref = _reference(dash)
    for var in VARS:
        b = _orbits(dash, var)["bifurcations"]
        np.testing.assert_allclose(np.sort(b["w"]), ref.folds(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(_orbits(dash, var)["points"]["value"], ref.to_dataframe()[var].to_numpy())
    assert np.all(np.abs(np.sort(_orbits(dash)["bifurcations"]["w"]) - first) > 1e-3)  # a different case
    dash.spectra.orbits_toggle.value = False
    for var in VARS:
        o = _orbits(dash, var)
        assert o["stable"]["xs"] == [] and o["unstable"]["xs"] == [] and o["points"]["w"].size == 0
        assert o["bifurcations"]["w"].size == 0 and o["legend"] == [False, False, False]
    assert dash.spectra.orbits.status == "" and dash.spectra.orbits.branches is None
    dash.params.tp = 2.01  # off: no computation
    assert len(calls) == 2
    dash.spectra.orbits.enabled = True  # back on: the cached branches of 2.01, same object
    assert len(calls) == 3
    np.testing.assert_allclose(np.sort(_orbits(dash)["bifurcations"]["w"]), first, rtol=0, atol=0)


def test_cached_by_parameters(dash, monkeypatch):
    computed = []
    real = branches_mod.compute_branches

    def counting(*args, **kw):
        computed.append(args[1:3])
        return real(*args, **kw)

    monkeypatch.setattr(branches_mod, "compute_branches", counting)
    branches_mod.cached_branches.clear()  # earlier tests of this process computed the same case
    dash.spectra.orbits.enabled = True
    bs = dash.spectra.orbits.branches
    assert computed == [(W_MIN, W_MAX)]
    dash.spectra.orbits.enabled = False
    dash.spectra.orbits.enabled = True
    assert dash.spectra.orbits.branches is bs and len(computed) == 1  # from the cache: not recomputed
    # (how fast the cached overlay comes back is measured by benchmarks/bench_overlay_cache.py)
    # the integrator is not part of the key (the orbits are those of the RK4 map): kept, and said
    dash.params.method = "dopri5"
    assert dash.runner.run.key[6] == "dopri5"
    assert dash.spectra.orbits.branches is bs and "RK4 period map" in dash.spectra.orbits.status


def test_failures_are_messages_and_clear_the_overlay(dash, monkeypatch):
    dash.spectra.orbits.enabled = True
    assert _orbits(dash)["bifurcations"]["w"].size == 2

    def broken(key, progress=None):
        raise FloatingPointError("overflow in the period map")

    monkeypatch.setattr(branches_mod, "cached_branches", broken)
    dash.params.zeta = 0.05
    o = dash.spectra.orbits
    assert o.error == o.status == "The branch computation failed: FloatingPointError: overflow in the period map"
    assert "Traceback" not in o.status and not o.busy and o.branches is None
    assert dash.spectra.orbits_status.object == markdown_literal(o.status)  # shown as text
    for var in VARS:  # the old case's branches are not left over the new sweep
        assert _orbits(dash, var)["points"]["w"].size == 0
    assert dash.runner.run.key[1] == 0.05 and dash.runner.error == ""  # the sweep itself is fine


def test_latest_request_wins_and_outdated_runs_are_abandoned(dash, monkeypatch):
    """A slow computation for an old case finishing after a newer one must not replace it;
    a computation that is outdated stops at its next seed."""
    runner = dash.spectra.orbits
    real = branches_mod.cached_branches
    release = threading.Event()
    old_key = branches_mod.branch_key(dash.runner.run.key)

    started = threading.Event()

    def slow_for_old(key, progress=None):
        if key == old_key:
            started.set()
            assert release.wait(30), "never released"
        return real(key, None)

    monkeypatch.setattr(branches_mod, "cached_branches", slow_for_old)
    worker = threading.Thread(target=runner.request, args=(dash.runner.run,), kwargs={"threaded": False})
    worker.start()
    assert started.wait(30)  # the old computation is in flight (and held there)
    assert runner.busy
    dash.params.tp = 2.05
    runner.enabled = True  # requests the new case's branches (inline); they finish first
    new_key = branches_mod.branch_key(dash.runner.run.key)
    assert runner.key == new_key and not runner.busy
    release.set()
    worker.join(30)
    assert not worker.is_alive()
    assert runner.key == new_key  # the old one, finished later, was dropped
    assert runner.branches.case.tp == pytest.approx(2.05)
    stale = branches_mod._SeedProgress(runner, ticket=runner.requests.latest - 1)
    with pytest.raises(branches_mod.Abandoned):
        stale(3, 10)
    branches_mod._SeedProgress(runner, ticket=runner.requests.latest)(3, 10)  # the current one goes on


def test_runs_in_panel_thread_pool_when_asked(dash, monkeypatch):
    had_threads = pn.config.nthreads
    pn.config.nthreads = 2
    try:
        runner = dash.spectra.orbits
        done = threading.Event()
        runner.param.watch(lambda e: done.set() if not e.new else None, ["busy"])
        statuses = [runner.status]
        runner.param.watch(lambda e: statuses.append(e.new), ["status"])
        on_pool = []
        real = branches_mod.cached_branches
        monkeypatch.setattr(branches_mod, "cached_branches",
                            lambda key, progress=None: on_pool.append(threading.current_thread()) or real(key, progress))
        runner.request(dash.runner.run, threaded=True)
        assert done.wait(60), "the branch computation never finished"
        # (the pool may finish before this thread looks, so the statuses are read as they were set)
        assert any(s.startswith("Computing branches") for s in statuses), statuses
        assert on_pool and on_pool[0] is not threading.main_thread()  # it ran on Panel's pool
        assert not runner.busy and runner.key == branches_mod.branch_key(dash.runner.run.key)
        assert len(runner.branches.folds()) == 2
    finally:
        pn.config.nthreads = had_threads


# -- in a browser -------------------------------------------------------------------------------
JS_ORBITS = """(v) => {
  if (!window.Bokeh || !Bokeh.documents) return null;
  const get = (doc, name) => {
    const m = doc.get_model_by_name(name);
    if (!m) return null;
    return m.data instanceof Map ? Object.fromEntries(m.data) : m.data;
  };
  for (const doc of Bokeh.documents) {
    const st = get(doc, 'orbits-stable-' + v), un = get(doc, 'orbits-unstable-' + v);
    const bif = get(doc, 'bifurcations-' + v), pts = get(doc, 'orbit-points-' + v);
    if (!st) continue;
    return {stable: st.xs.length, unstable: un.xs.length, unstable_points: un.xs.length ? un.xs[0].length : 0,
            fold_w: Array.from(bif.w), types: Array.from(bif.type), points: Array.from(pts.w).length};
  }
  return null;
}"""


@pytest.mark.ui
def test_browser_toggle_draws_the_overlay_without_errors():
    pytest.importorskip("playwright")
    from dashboard_browser import browser_page, chromium_path, point_xy, served_dashboard, wait_for_spectra
    from dashboard_browser import wait_until as wait

    if chromium_path() is None:
        pytest.skip("needs Debian's chromium (apt-get install chromium)")

    with served_dashboard() as (url, sessions), browser_page() as page:
        page.goto(url + f"?w_min={W_MIN}&w_max={W_MAX}")
        wait_for_spectra(page)
        d = sessions[-1]
        assert d.runner.run.key[3:5] == (W_MIN, W_MAX)
        assert page.evaluate(JS_ORBITS, "fd_std")["points"] == 0  # off: nothing drawn
        page.locator(".orbits-toggle button").first.click()
        shown = {v: wait(lambda v=v: (o := page.evaluate(JS_ORBITS, v)) and len(o["fold_w"]) == 2 and o, f"overlay {v}")
                 for v in VARS}
        folds = d.spectra.orbits.branches.folds()
        for v, o in shown.items():
            assert o["stable"] == 2 and o["unstable"] == 1 and o["unstable_points"] > 2
            assert o["types"] == ["fold", "fold"]
            np.testing.assert_allclose(o["fold_w"], folds, rtol=0, atol=1e-12)
            np.testing.assert_allclose(o["fold_w"], FOLDS_2_01, atol=2e-6)
        status = wait(lambda: (s := page.locator(".orbits-status p").first.inner_text()) and "fold" in s and s,
                      "status text")
        assert "2 folds" in status and "Traceback" not in status
        # hovering the first fold marker names it and gives its multipliers (one is +1)
        fold = d.spectra.orbits.branches.bifurcations[0]
        page.mouse.move(*point_xy(page, "fd_std", fold.w, fold.orbit.fd_std))
        tip = wait(lambda: [t for t in page.locator(".bk-tooltip-content").all_inner_texts() if "bifurcation" in t],
                   "fold tooltip", timeout=10)[0]
        assert "fold (saddle-node" in tip and f"{fold.w:.6f}" in tip and "1.0000" in tip
        page.mouse.move(5, 5)
        page.locator(".orbits-toggle button").first.click()  # off again: cleared in the page
        wait(lambda: page.evaluate(JS_ORBITS, "fd_mean")["points"] == 0, "overlay cleared")
        assert page.errors == []
