"""Dashboard components without a browser: set parameters, assert on the plotted data."""
from __future__ import annotations

import io
import math
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import panel as pn
import param
import pytest

import hypoid
from hypoid import ImpactType

from hypoid.components import compute
from hypoid.components.dashboard import Dashboard
from hypoid.reporting.gallery import representatives
from hypoid.components.parameters import SweepParameters, case_from_key, table_defaults
from hypoid.components.verdict import verdict


@pytest.fixture(autouse=True)
def _reset_panel_state():
    yield
    pn.state.reset()


@pytest.fixture
def dash():
    return Dashboard(sync_url=False)


def _plotted(d, var="fd_std"):
    return d.spectra.plotted(var)


def _expected(case, frequencies=None):
    return hypoid.sweep(case, frequencies)


# -- parameters -------------------------------------------------------------------------------
def test_defaults_are_table2_at_2_01():
    p = SweepParameters()
    assert (p.tp, p.zeta) == (2.01, 0.04)
    assert p.k_a == [0.053] and p.k_phi == [-0.57] and p.e_a == [0.49]
    case = p.case()
    ref = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    assert case.mesh.k.amplitudes == pytest.approx(ref.mesh.k.amplitudes)
    assert case.mesh.k.phases == pytest.approx(ref.mesh.k.phases)  # x pi converted back to rad


def test_tp_between_rows_uses_interpolated_mesh():
    p = SweepParameters()
    p.tp = 1.7
    mesh = hypoid.default_table().mesh_at(1.7)
    assert p.k_a[0] == pytest.approx(mesh.k.amplitudes[0], abs=1e-6)
    assert p.lambda_p_phi[0] == pytest.approx(mesh.lambda_p.phases[0] / math.pi, abs=1e-6)
    assert 0.053 < p.k_a[0] < 0.137  # between the neighbouring rows


def test_edits_kept_with_tp_in_one_batch_and_reset_restores():
    p = SweepParameters()
    p.param.update(tp=1.37, k_a=[0.2])  # as a shared URL applies them
    assert p.k_a == [0.2]
    p.reset_mesh()
    assert p.k_a == [0.137]
    p.set_harmonic("e", 0, amplitude=0.3, phase=0.5)
    assert (p.e_a, p.e_phi) == ([0.3], [0.5])
    p.add_harmonic("k")
    assert len(p.k_a) == len(p.k_phi) == 2
    case = p.case()
    assert case.mesh.k.nharm == 2
    p.remove_harmonic("k")
    assert len(p.k_a) == 1


# -- spectra ----------------------------------------------------------------------------------
def test_default_spectra_plot_the_sweep(dash):
    ref = _expected(hypoid.LoadCase.from_table(2.01, zeta=0.04))
    for var in ("fd_std", "fd_mean"):
        pl = _plotted(dash, var)
        for d in ("up", "down"):
            np.testing.assert_allclose(pl["lines"][d]["value"], ref.branch(d)[var].values, rtol=1e-12)
        m = pl["markers"]
        assert len(m["value"]) == 2 * ref.frequency.size
        up = m["branch"] == "up"
        np.testing.assert_allclose(m["value"][up], ref.branch("up")[var].values, rtol=1e-12)
        assert list(m["type"][up]) == [t.name for t in ref.impacts("up")]
        assert pl["fs"] == pytest.approx(1.74 * 2.01)
    # the paper at Tp 2.01: a softening jump with a hysteresis loop just below w = 1
    pl = _plotted(dash)
    assert len(pl["hysteresis"]["x0"]) >= 1 and 0.8 < pl["hysteresis"]["x0"][0] < 1.0
    assert pl["jumps"], "located jumps are drawn"


def test_tp_change_replots_with_the_new_sweep(dash):
    before = _plotted(dash)["markers"]["value"].copy()
    dash.params.tp = 2.81
    after = _plotted(dash)["markers"]["value"]
    assert not np.allclose(before, after)
    ref = _expected(hypoid.LoadCase.from_table(2.81, zeta=0.04))
    np.testing.assert_allclose(after[_plotted(dash)["markers"]["branch"] == "up"],
                               ref.branch("up")["fd_std"].values, rtol=1e-12)
    assert _plotted(dash)["hysteresis"]["x0"] == []  # Tp 2.81: no jump


def test_table2_preset_buttons_set_the_load(dash):
    dash.controls.preset.value = "1.37"
    assert dash.params.tp == 1.37 and dash.params.k_a == [0.137]
    assert dash.runner.run.key[0] == 1.37
    dash.params.tp = 1.5  # between rows: no preset highlighted
    assert dash.controls.preset.value is None


def test_throttled_slider_release_drives_the_run(dash):
    slider = dash.controls.tp
    slider.value = 1.5  # dragging: no run yet
    assert dash.runner.run.key[0] == 2.01
    with param.edit_constant(slider):
        slider.value_throttled = 1.5  # released
    assert dash.params.tp == 1.5 and dash.runner.run.key[0] == 1.5


def test_served_slider_releases_are_handled_without_panels_wait(dash, monkeypatch):
    """Served, Panel handles a change from the page 50 ms later (a timeout callback); the load,
    damping and frequency-range sliders' are scheduled at once (Panel's ``_priority_changes``)."""
    from bokeh.document import Document

    class Session:  # what Panel asks of a served document's session here
        pass

    session = Session()
    scheduled = []
    monkeypatch.setattr(pn.state, "execute", lambda cb, schedule=False: scheduled.append(cb))

    def handle(widget, new):
        doc = Document()
        doc._session_context = lambda: session
        timeouts = []
        doc.add_timeout_callback = lambda cb, ms: timeouts.append(ms)
        root = widget.get_root(doc)
        scheduled.clear()
        widget._server_change(doc, root.ref["id"], None, "value", widget.value, new)
        return timeouts, len(scheduled)

    assert handle(pn.widgets.FloatSlider(start=0, end=1, value=0.5), 0.6) == ([50], 0)  # Panel's wait
    for w, new in ((dash.controls.tp, 2.1), (dash.controls.zeta, 0.05), (dash.controls.w_range, (0.2, 2.0))):
        assert handle(w, new) == ([], 1), w


def test_collapsed_mesh_cards_follow_the_load_when_opened(dash):
    """A load step updates the sliders of the open card (k) at once; a collapsed card's sliders
    keep their values until the card opens, and then show the harmonics of the current load."""
    card = dash.controls.harmonics["lambda_p"]
    assert card._layout.collapsed and not dash.controls.harmonics["k"]._layout.collapsed
    (k_amp, _), = dash.controls.harmonics["k"]._sliders
    (amp, phase), = card._sliders
    before = amp.value
    dash.params.tp = 2.51
    assert k_amp.value == dash.params.k_a[0]
    assert amp.value == before != dash.params.lambda_p_a[0]  # not yet: the card is closed
    card._layout.collapsed = False
    assert (amp.value, phase.value) == (dash.params.lambda_p_a[0], dash.params.lambda_p_phi[0])
    dash.params.tp = 1.38  # open now: it follows at once
    assert amp.value == dash.params.lambda_p_a[0] != before


def test_url_and_harmonic_sliders_follow_a_load_step_once_its_sweep_has_landed(dash, monkeypatch):
    """Served, a load step's sweep runs on the pool; the URL and the open card's sliders follow
    the parameters once the newest sweep has landed (sent earlier, their messages compete with
    it), each once however many steps came meanwhile; with nothing in flight, at once."""
    import functools
    from panel.io.location import Location

    from hypoid.components.dashboard import ensure_thread_pool
    from hypoid.components.url import UrlState

    (k_amp, _), = dash.controls.harmonics["k"]._sliders
    location = Location(search="")
    UrlState(location, defer=dash.runner.after_landing).sync(dash.params, {"tp": "tp"})
    gate, landed = threading.Event(), threading.Event()
    real = compute.cached_sweep
    monkeypatch.setattr(compute, "cached_sweep", lambda key, progress=None: gate.wait(60) and real(key, progress))
    monkeypatch.setattr(dash.runner, "request", functools.partial(type(dash.runner).request, dash.runner, threaded=True))
    seen, urls = [], []  # (load of the applied run, k amplitude) whenever the slider moves; URLs written

    def moved(event):
        seen.append((dash.runner.run.key[0], event.new))
        landed.set()

    k_amp.param.watch(moved, ["value"])
    location.param.watch(lambda e: urls.append((dash.runner.run.key[0], e.new)), ["search"])
    before, url_before = k_amp.value, location.search
    had_threads = pn.config.nthreads
    ensure_thread_pool()
    try:
        dash.params.tp = 2.51
        dash.params.tp = 2.61  # supersedes the 2.51 sweep in flight
        assert dash.runner.busy and k_amp.value == before and location.search == url_before
        gate.set()
        assert landed.wait(60), "the sliders never followed"
        pn.state._thread_pool.submit(lambda: None).result(60)  # (the pool's other job is done too)
        k_261 = hypoid.LoadCase.from_table(2.61).mesh.k.amplitudes[0]
        # both after the 2.61 sweep landed, once each
        assert seen == [(2.61, pytest.approx(k_261))] and k_261 != pytest.approx(before)
        assert urls == [(2.61, "?tp=2.61")]
        calls = []
        dash.runner.after_landing(lambda: calls.append(dash.runner.busy))
        assert calls == [False]  # nothing in flight: at once
    finally:
        gate.set()
        pn.config.nthreads = had_threads


def test_harmonic_and_grid_controls(dash):
    amp, phase = dash.controls.harmonics["k"]._sliders[0]
    with param.edit_constant(amp):
        amp.value_throttled = 0.2
    assert dash.params.k_a == [0.2]
    assert dash.runner.run.result.case.mesh.k.amplitudes == [0.2]
    dash.params.param.update(w_min=0.5, w_max=1.5, w_step=0.02)
    assert dash.runner.run.result.frequency.size == 51
    assert len(_plotted(dash)["markers"]["value"]) == 102


def test_harmonic_buttons_add_and_remove_sliders(dash):
    k = dash.controls.harmonics["k"]
    assert len(k._sliders) == 1 and k.remove.disabled
    k.add.clicks += 1
    assert len(k._sliders) == 2 and dash.params.k_a == [0.053, 0.0]
    assert dash.runner.run.result.case.mesh.k.nharm == 2
    amp2, _ = k._sliders[1]
    with param.edit_constant(amp2):
        amp2.value_throttled = 0.02
    assert dash.runner.run.result.case.mesh.k.amplitudes == pytest.approx([0.053, 0.02])
    k.remove.clicks += 1
    assert len(k._sliders) == 1 and dash.runner.run.result.case.mesh.k.nharm == 1


def test_invalid_input_shows_message_and_keeps_plot(dash):
    before = _plotted(dash)["markers"]["value"].copy()
    dash.params.param.update(lambda_p_a=[0.6, 0.6], lambda_p_phi=[0.0, 0.0])  # radius would go negative
    assert "Invalid input" in dash.runner.error and "lambda_p" in dash.runner.error
    assert "Traceback" not in dash.runner.error
    assert dash.alert.visible
    np.testing.assert_array_equal(_plotted(dash)["markers"]["value"], before)
    dash.params.reset_mesh()
    assert dash.runner.error == "" and not dash.alert.visible


def test_results_are_cached_by_parameters(dash):
    first = dash.runner.run.result
    dash.params.tp = 1.37
    dash.params.tp = 2.01
    assert dash.runner.run.result is first


def test_latest_request_wins_over_a_slow_older_one(monkeypatch):
    runner = compute.SweepRunner()
    release = threading.Event()
    real = compute.cached_sweep

    started = threading.Event()

    def slow_for_old(key, progress=None):
        if key[0] == 1.37:
            started.set()
            assert release.wait(30), "never released"
        return real(key, progress)

    monkeypatch.setattr(compute, "cached_sweep", slow_for_old)
    old = SweepParameters(tp=1.37).key()
    new = SweepParameters(tp=2.81).key()
    worker = threading.Thread(target=runner.request, args=(old,), kwargs={"threaded": False})
    worker.start()
    assert started.wait(30)  # the old run is in flight, held before it can apply
    assert runner.busy
    runner.request(new, threaded=False)  # newer, finishes first
    assert runner.run.key == new
    release.set()
    worker.join(30)
    assert not worker.is_alive()
    assert runner.run.key == new  # the older result did not overwrite it
    assert runner.jumps is not None and runner.jumps.fs == pytest.approx(1.74 * 2.81)


# -- inspector ---------------------------------------------------------------------------------
def test_tap_selects_nearest_point_and_inspector_names_its_type(dash):
    res = dash.runner.run.result
    pt = res.point("down", 0.95)
    dash.spectra.on_tap(0.951, pt["fd_std"], "fd_std")
    assert (dash.selection.branch, dash.selection.w) == ("down", 0.95)
    sim = dash.inspector.sim
    assert sim.impact == pt["impact_type"] == ImpactType.D  # the paper's Figure 9: D at 0.95 down
    assert f"### {pt['impact_type'].name} " in dash.inspector.text.object
    assert pt["impact_type"].description in dash.inspector.text.object
    assert sim.stats["fd_std"] == pytest.approx(pt["fd_std"], rel=1e-6)
    # plotted: p with the backlash band, Fd with zero line, the phase plane, the spectrum
    figs = dash.inspector.figures
    p_fig = figs["p"]
    assert (p_fig.guides[0].bottom, p_fig.guides[0].top) == (-1, 1)
    np.testing.assert_array_equal(p_fig.source.data["x"], sim.t)
    np.testing.assert_array_equal(p_fig.source.data["y"], sim.p)
    assert figs["fd"].guides[0].location == 0 and figs["fd"].guides[0].dimension == "width"
    np.testing.assert_array_equal(figs["fd"].source.data["y"], sim.fd)
    np.testing.assert_array_equal(figs["phase"].source.data["x"], sim.p)
    np.testing.assert_array_equal(figs["phase"].source.data["y"], sim.dp)
    # every range shows the whole orbit (fitted at each redraw)
    for f in (p_fig, figs["fd"], figs["phase"]):
        for ax in ("x", "y"):
            rng, v = getattr(f.figure, f"{ax}_range"), np.asarray(f.source.data[ax])
            assert rng.start <= v.min() < v.max() <= rng.end
    spikes = figs["spectrum"].source.data
    assert spikes["x"][np.argmax(spikes["y"])] == pytest.approx(1.0)  # mesh harmonic dominates
    # the selected point is ringed on both spectra
    assert _plotted(dash)["selected"]["frequency"] == [0.95]


def test_inspector_redraw_rescans_no_models(dash, monkeypatch):
    """A new point redraws the four figures through their data: no model reference changes, so
    Bokeh never re-scans the document (four ~0.2 s scans per redraw with HoloViews panes)."""
    from bokeh.document import Document

    doc = Document()
    doc.add_root(dash.inspector.__panel__().get_root(doc))
    dash.selection.param.update(branch="up", w=1.0)  # the text pane's first update re-sends its stylesheets (Panel)
    scans = []
    monkeypatch.setattr(doc.models, "recompute", lambda: scans.append(1))
    dash.selection.param.update(branch="down", w=0.95)
    sim = dash.inspector.sim
    assert sim.w == pytest.approx(0.95) and sim.impact == ImpactType.D
    np.testing.assert_array_equal(dash.inspector.figures["p"].source.data["y"], sim.p)
    assert scans == []


def test_up_branch_point_from_the_paper(dash):
    dash.selection.param.update(branch="up", w=1.0)
    assert dash.inspector.sim.impact == ImpactType.S1  # Figure 8: up, w = 1.00, S1
    assert "### S1 " in dash.inspector.text.object


# -- gallery, verdict, downloads -------------------------------------------------------------------
def test_gallery_has_one_representative_per_type_present(dash):
    res = dash.runner.run.result
    present = {t for d in res.directions for t in res.impacts(d)} - {ImpactType.UNKNOWN}
    items = dash.gallery.items(dash.runner.run)
    assert {t for t, _, _ in items} == present
    for t, branch, sim in items:
        assert sim.impact == t  # the time history shown really is of that type
    layout = dash.gallery.build(dash.runner.run)
    assert len(layout.objects) == 1 + 2 * len(items)
    assert representatives(res)[ImpactType.N1][0] in ("up", "down")


def test_verdict_jumps_expected_and_linear(dash):
    v = verdict(dash.runner.run.result, dash.runner.jumps)
    ref = dash.runner.run.result.summary()
    assert v["ratio"] == pytest.approx(ref["max_std"] / ref["fs"])
    assert v["expected"] and v["found"] >= 1
    assert "Jumps expected" in dash.verdict.text.object
    assert dash.verdict.ratio.value == pytest.approx(v["ratio"], rel=1e-5)
    dash.params.tp = 3.27
    assert "Linear" in dash.verdict.text.object and "no jump found" in dash.verdict.text.object


def test_downloads_are_valid_files(dash):
    csv = dash.downloads._csv().getvalue().decode()
    df = pd.read_csv(io.StringIO(csv))
    assert len(df) == 482 and set(df["direction"]) == {"up", "down"}
    assert set(df["impact"]) <= {t.name for t in ImpactType}
    import netCDF4

    raw = dash.downloads._netcdf().getvalue()
    with netCDF4.Dataset("inmemory.nc", memory=raw) as nc:
        assert nc.variables["fd_std"].shape == (2, 241)
        np.testing.assert_allclose(nc.variables["fd_std"][0, :], dash.runner.run.result.branch("up")["fd_std"].values)
    assert dash.downloads.csv.filename == "hypoid_sweep_tp2.01_zeta0.04.csv"


def test_case_from_key_rejects_mismatched_phases():
    key = SweepParameters().key()
    harm = list(key[2])
    harm[5] = ()  # k phases removed
    with pytest.raises(hypoid.ValidationError):
        case_from_key((*key[:2], tuple(harm), *key[3:]))
    assert table_defaults(0.99)["k_a"] == [0.231]


# -- notebook and CLI --------------------------------------------------------------------------------
def test_dashboard_displays_in_a_jupyter_cell(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import panel as pn\npn.extension()"),
                nbformat.v4.new_code_cell("from hypoid.components.dashboard import Dashboard\nd = Dashboard()\nd")]
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": "."}}).execute()
    outputs = nb.cells[1].outputs
    assert not [o for o in outputs if o.output_type == "error"]
    mimes = {m for o in outputs if o.output_type in ("display_data", "execute_result") for m in o.data}
    assert "application/vnd.holoviews_exec.v0+json" in mimes


def test_serve_cli_rejects_bad_input():
    cases = ((["--port", "abc"], "--port"), (["--port", "70000"], "outside"),
             (["--allow-websocket-origin", "bad origin"], "origin"))
    # the three interpreters start at once (each start is single-threaded: they share the cores)
    procs = [subprocess.Popen([sys.executable, "-c", "import sys; from hypoid.cli import main; sys.exit(main())",
                               "serve", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for args, _ in cases]
    for proc, (_, needle) in zip(procs, cases):
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 2, err
        assert len(err.strip().splitlines()) == 1 and needle in err


def test_serve_cli_serves_the_dashboard():
    import urllib.request

    from dashboard_browser import free_port

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from hypoid.cli import main; sys.exit(main())",
                             "serve", "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + 90
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as r:
                    body = r.read().decode()
                break
            except OSError:
                if time.monotonic() > end or proc.poll() is not None:
                    raise
                time.sleep(0.3)
        assert r.status == 200 and "hypoid" in body
    finally:
        proc.terminate()
        proc.wait(20)


def test_serve_cli_defaults():
    from hypoid.cli.main import build_parser
    from hypoid.components.serve import check_args

    args = build_parser().parse_args(["serve"])
    assert check_args(args) == (5006, "127.0.0.1", ["127.0.0.1:5006", "localhost:5006"])
