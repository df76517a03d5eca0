"""The operating map's dataset (#17): rows equal independent sweeps, the same builder as
``hypoid map --regime``, rows reused from a cache, cancellation, dask equals local bit for bit,
and the attached exact boundary agrees with the map's own hysteresis cells."""
from __future__ import annotations

import numpy as np
import param
import pytest
import xarray as xr

import hypoid
from hypoid.analysis.jumps import hysteresis_intervals
from hypoid.analysis.operating_map import (attach_boundary, boundary_of, operating_map, refinement_levels,
                                           refinement_plan, regime_map, thinned_grid)
from hypoid.studies.backends import make_backend

W = hypoid.frequency_grid(0.8, 1.1, 0.02)
LOADS = [1.37, 2.01, 2.9]
CASE = hypoid.LoadCase.from_table(2.01, zeta=0.04)


@pytest.fixture(scope="module")
def om():
    return operating_map(CASE, loads=LOADS, frequencies=W)


class RecordingBackend:
    """The study's local backend, recording the loads of the rows it is given."""

    def __init__(self):
        self.inner = make_backend("local", workers=2)
        self.loads = []

    def __enter__(self):
        self.inner.__enter__()
        return self

    def __exit__(self, *exc):
        self.inner.__exit__(*exc)

    def imap_unordered(self, fn, items):
        self.loads += [c.tp for c in items]
        return self.inner.imap_unordered(fn, items)


def test_cells_equal_independent_sweeps_of_the_same_loads(om):
    for tp in LOADS:
        r = hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=0.04), W)
        row = om.sel(tp=tp)
        np.testing.assert_array_equal(row["impact"].values, r.dataset["impact"].values)
        np.testing.assert_array_equal(row["fd_std"].values, r.dataset["fd_std"].values)
        np.testing.assert_array_equal(row["worst_impact"].values, r.dataset["impact"].values.max(axis=0))
        np.testing.assert_allclose(row["std_over_fs"].values, r.dataset["fd_std"].values / r.fs, rtol=1e-15)
        # the hysteresis cells are the sweep's own hysteresis intervals (jumps.py's rule)
        flagged = W[row["hysteresis"].values.astype(bool)]
        spans = hysteresis_intervals(r)
        expect = [w for w in W if any(a <= w <= b for a, b in spans)]
        np.testing.assert_array_equal(flagged, expect)
    # the paper's picture: impacts and hysteresis at Tp 2.01 near resonance, none at 2.9
    assert om["hysteresis"].sel(tp=2.01).sum() > 0 and om["hysteresis"].sel(tp=2.9).sum() == 0
    assert (om["worst_impact"].sel(tp=2.01) == hypoid.ImpactType.D).any()
    assert (om["impact"].sel(tp=2.9) == hypoid.ImpactType.N1).all()
    assert om.attrs["case_tp"] == 2.01 and om.attrs["mesh"] == "table"


def test_regime_map_is_the_same_dataset(om, tmp_path):
    rm = regime_map(LOADS, 0.04, W)
    path = tmp_path / "regime.nc"
    rm.to_netcdf(path)
    back = xr.open_dataset(path).load()
    for name in om.data_vars:
        xr.testing.assert_identical(back[name], om[name])


def test_rows_are_reused_across_refinements_and_a_cancelled_map_keeps_its_finished_rows():
    lo, hi = 2.0, 2.2
    levels = refinement_levels(lo, hi, (3, 5))
    assert levels[0].tolist() == [2.0, 2.1, 2.2] and levels[1].size == 5
    rows, be = {}, RecordingBackend()
    w = hypoid.frequency_grid(0.9, 1.0, 0.05)
    first = operating_map(CASE, loads=levels[0], frequencies=w, rows=rows, backend=be)
    second = operating_map(CASE, loads=levels[1], frequencies=w, rows=rows, backend=be)
    assert sorted(be.loads) == sorted(levels[1].tolist())  # each load computed once
    xr.testing.assert_identical(second["impact"].sel(tp=levels[0]), first["impact"])
    # another damping invalidates every row; cancelled after its first row
    seen = []
    out = operating_map(CASE.copy(zeta=0.05), loads=levels[0], frequencies=w, rows=rows, workers=1,
                        progress=lambda done, total: seen.append((done, total)), cancelled=lambda: True)
    assert out is None and seen == [(0, 3), (1, 3)]
    assert len(rows) == 5 + 1


def test_thinned_grid_keeps_every_4th_frequency_and_both_ends():
    w = hypoid.frequency_grid()  # 0.1..2.5 step 0.01: 241 frequencies
    thin = thinned_grid(w)
    np.testing.assert_array_equal(thin, w[::4])
    assert thin.size == 61 and thin[0] == w[0] and thin[-1] == w[-1]
    odd = hypoid.frequency_grid(0.8, 1.3, 0.01)  # 51: 4 does not divide 50, the last one is kept
    np.testing.assert_array_equal(thinned_grid(odd), np.r_[odd[::4], odd[-1]])
    small = hypoid.frequency_grid(0.7, 1.3, 0.02)  # 31: every 2nd keeps at least 12
    np.testing.assert_array_equal(thinned_grid(small), small[::2])
    np.testing.assert_array_equal(thinned_grid(W), W)  # 16: not thinned
    plan = refinement_plan(0.99, 3.27, w)
    assert [(loads.size, f.size) for loads, f in plan] == [(12, 61), (24, 241), (48, 241)]


@pytest.fixture
def empty_caches(monkeypatch):
    """The dashboard map's row and boundary caches, empty for this test."""
    from hypoid.components import map_runner

    monkeypatch.setattr(map_runner, "ROWS", map_runner.BoundedCache(map_runner.ROW_CACHE_ITEMS))
    monkeypatch.setattr(map_runner, "BOUNDARIES", map_runner.BoundedCache(map_runner.BOUNDARY_CACHE_ITEMS))
    return map_runner


@pytest.fixture
def fresh_caches(empty_caches, monkeypatch):
    """Empty caches, and no exact boundary computed after the finest level (seconds of
    continuation that these tests do not look at: the runner reports why)."""
    map_runner = empty_caches

    def no_curves(*args, **kwargs):
        raise ValueError("not computed in this test")

    monkeypatch.setattr(map_runner, "boundary_curves", no_curves)
    return map_runner


def test_dashboard_coarse_map_is_the_thinned_grid_and_the_refinements_replace_it(fresh_caches, monkeypatch):
    """The runner's first map: 12 loads on every 4th frequency, each row equal to an independent
    sweep of that load on that thin grid; then 24 and 48 loads on the full grid replace it."""
    from hypoid.components.parameters import SweepParameters, case_from_key

    params = SweepParameters(w_min=0.8, w_max=1.28, w_step=0.01)  # 49 frequencies: 13 in the coarse map
    runner, shown, progress = fresh_caches.MapRunner(), [], []
    runner.param.watch(lambda e: shown.append(e.new), ["dataset"])
    runner.param.watch(lambda e: progress.append(e.new.split(" — ")[0]), ["status"])
    # each status redraws the map's title in the browser: between a level's first and last row at
    # most one per PROGRESS_INTERVAL (here: none)
    monkeypatch.setattr(fresh_caches, "PROGRESS_INTERVAL", 1e9)
    runner.request(params.key(), threaded=False)
    # (the 48-load level starts with the 24 rows it shares with the 24-load level, from the cache)
    assert [s for s in progress if "rows" in s] == [f"computing {n} loads: rows {k}/{n}"
                                                    for n, first in ((12, 0), (24, 0), (48, 24)) for k in (first, n)]
    w = hypoid.frequency_grid(0.8, 1.28, 0.01)
    maps = [ds for i, ds in enumerate(shown) if i == 0 or ds is not shown[i - 1]]  # (the curves re-apply the last)
    assert [(ds.sizes["tp"], ds.sizes["frequency"]) for ds in maps] == [(12, 13), (24, 49), (48, 49)]
    coarse = maps[0]
    np.testing.assert_array_equal(coarse["frequency"].values, w[::4])
    case = case_from_key(params.key())
    for tp in coarse["tp"].values[[0, 5, 11]]:
        r = hypoid.sweep(hypoid.LoadCase.from_table(float(tp), zeta=case.zeta), w[::4])
        np.testing.assert_array_equal(coarse["impact"].sel(tp=tp).values, r.dataset["impact"].values)
        np.testing.assert_array_equal(coarse["fd_std"].sel(tp=tp).values, r.dataset["fd_std"].values)
    assert (coarse["worst_impact"] == hypoid.ImpactType.D).any()  # the resonance is in it
    assert runner.dataset is maps[-1]
    assert "48 loads × 49 frequencies" in runner.status and "not computed in this test" in runner.status
    # the cells shown are the full grid's now (the figure draws each map's own cells)
    from hypoid.reporting.map_columns import cell_columns

    widths = np.asarray(cell_columns(runner.dataset)["right"]) - np.asarray(cell_columns(runner.dataset)["left"])
    thin_widths = np.asarray(cell_columns(coarse)["right"]) - np.asarray(cell_columns(coarse)["left"])
    np.testing.assert_allclose(widths, 0.01, rtol=1e-9)
    np.testing.assert_allclose(thin_widths, 0.04, rtol=1e-9)
    # a return to these parameters computes nothing: every level's rows, thin ones included, are cached
    rows = len(fresh_caches.ROWS)
    assert rows == 12 + 48
    shown.clear()
    runner.request(params.key(), threaded=False, force=True)
    assert [ds.sizes["tp"] for ds in shown][:3] == [12, 24, 48] and len(fresh_caches.ROWS) == rows


def test_a_newer_request_stops_the_maps_boundary_curves(empty_caches, monkeypatch):
    """The exact boundary the runner computes after the finest level stops when a newer request
    supersedes the map: the curves' first poll holds until the main thread has issued the newer
    ticket (events, no sleep), then answers "cancelled" and the continuation asks no more; nothing
    is cached or overlaid."""
    import threading

    from hypoid.components.parameters import SweepParameters

    map_runner, real = empty_caches, empty_caches.boundary_curves
    started, superseded = threading.Event(), threading.Event()
    answers, results = [], []

    def observed(*args, cancelled, **kwargs):
        def poll():
            if not started.is_set():
                started.set()
                superseded.wait(120)
            answers.append(cancelled())
            return answers[-1]

        results.append(real(*args, cancelled=poll, **kwargs))
        return results[-1]

    monkeypatch.setattr(map_runner, "boundary_curves", observed)
    runner = map_runner.MapRunner()
    worker = threading.Thread(target=runner.request, args=(SweepParameters(w_min=0.9, w_max=1.0, w_step=0.05).key(),),
                              kwargs={"threaded": False})
    worker.start()
    try:
        assert started.wait(300), "the boundary curves never started"
        assert runner.dataset.sizes["tp"] == 48  # the finest map is shown; its curves are computing
        runner.requests.issue()  # what a newer request does first: this map's ticket is outdated
    finally:
        superseded.set()
        worker.join(120)
    assert not worker.is_alive()
    assert results == [None] and answers == [True]
    assert len(map_runner.BOUNDARIES) == 0 and runner.boundary is None
    assert "exact boundary" not in runner.status.replace("exact boundary curves: computing…", "")


def test_operating_map_cancelled_during_its_boundary_curves_returns_none():
    polls = []

    def cancelled():  # asked once after the one row, then by the curves: cancel there
        polls.append(1)
        return len(polls) >= 2

    w = hypoid.frequency_grid(0.9, 1.0, 0.05)
    assert operating_map(CASE, loads=[2.01], frequencies=w, boundary=True, cancelled=cancelled) is None
    assert len(polls) == 2


def test_fixed_mesh_rows_hold_the_case_mesh():
    case = CASE.copy(e=([0.3], [0.74 * np.pi]))  # not the table's mesh: the load varies alone
    ds = operating_map(case, loads=[1.8, 2.4], frequencies=W)
    assert ds.attrs["mesh"] == "fixed"
    r = hypoid.sweep(case.copy(tp=2.4), W)
    np.testing.assert_array_equal(ds["impact"].sel(tp=2.4).values, r.dataset["impact"].values)


def test_bad_input_names_the_field():
    with pytest.raises(hypoid.ValidationError, match="loads"):
        operating_map(CASE, loads=[0.5, 2.0], frequencies=W)
    with pytest.raises(hypoid.ValidationError, match="n_loads"):
        operating_map(CASE, n_loads=1, frequencies=W)
    with pytest.raises(hypoid.ValidationError, match="counts"):
        refinement_levels(1, 2, (12, 6))


@pytest.mark.slow
def test_map_on_a_dask_local_cluster_equals_the_local_map_bit_for_bit(om):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        remote = operating_map(CASE, loads=LOADS, frequencies=W, backend=make_backend("dask", client=client))
    for name in om.data_vars:
        xr.testing.assert_identical(remote[name], om[name])


@pytest.mark.slow
def test_attached_boundary_encloses_the_maps_hysteresis_cells(om):
    w = hypoid.frequency_grid(0.7, 1.2, 0.01)
    loads = [1.6, 2.3, 2.9]
    ds = operating_map(CASE, loads=loads, frequencies=w, boundary=True)
    b = boundary_of(ds)
    star = b["critical_load"]
    assert 2.7 < star < 2.73  # the exact Tp* at zeta 0.04 (#16: in [2.7225, 2.7263] by bisection, 2.716 exact)
    folds = [c for c in b["curves"] if c[0] == "fold"]
    assert folds and any(c[0] == "grazing" for c in b["curves"])
    for tp in loads:
        hyst = w[ds["hysteresis"].sel(tp=tp).values.astype(bool)]
        if tp > star:
            assert hyst.size == 0
            continue
        # the fold frequencies at this load: where a fold curve crosses it
        edges = []
        for _, _, fw, ftp in folds:
            s = np.sign(ftp - tp)
            k = np.flatnonzero(s[:-1] * s[1:] < 0)
            edges += [fw[i] + (tp - ftp[i]) * (fw[i + 1] - fw[i]) / (ftp[i + 1] - ftp[i]) for i in k]
        assert len(edges) >= 2 and hyst.size > 0
        step = 0.01 + 1e-9
        assert min(edges) - step <= hyst.min() and hyst.max() <= max(edges) + step


def test_notebook_overlay_draws_the_cells_of_the_map(om):
    import holoviews as hv

    import hypoid.reporting.map_figure  # noqa: F401  (registers ds.hypoid)

    overlay = om.hypoid.plot(view="up")
    rects = overlay.get(0)
    assert isinstance(rects, hv.Rectangles) and len(rects) == om.sizes["tp"] * om.sizes["frequency"]
    r = hypoid.sweep(hypoid.LoadCase.from_table(2.9, zeta=0.04), W)
    labels = rects.dframe()
    row = labels[np.isclose(labels["y"], 2.9)]
    assert [lab.split(":")[0] for lab in row["label"]] == [hypoid.ImpactType(int(c)).name
                                                          for c in r.dataset["impact"].values[0]]
    hv.renderer("bokeh").get_plot(overlay)  # it renders


@pytest.mark.slow
def test_the_dashboard_map_runs_its_rows_on_the_scheduler_hypoid_scheduler_names(monkeypatch):
    """``HYPOID_SCHEDULER`` (what ``hypoid serve --scheduler`` sets) sends the dashboard map's rows
    to that dask scheduler: the scheduler runs tasks, the map says where it ran, and its cells equal
    a local operating_map of the same loads bit for bit."""
    from distributed import Client, LocalCluster

    from hypoid.components import map_runner
    from hypoid.components.parameters import SweepParameters, case_from_key, table_of

    key = SweepParameters(w_min=0.8, w_max=1.1, w_step=0.02).key()
    monkeypatch.setattr(map_runner, "ROWS", map_runner.BoundedCache(map_runner.ROW_CACHE_ITEMS))  # none cached
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as probe:
        monkeypatch.setenv(map_runner.ENV_SCHEDULER, cluster.scheduler_address)
        runner = map_runner.MapRunner()
        try:
            runner.request(key, threaded=False)
            transitions = probe.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)
        finally:
            for client in map_runner._clients.values():
                client.close()
            map_runner._clients.clear()
    assert runner.error == ""
    assert runner.where.startswith(f"the dask cluster at {cluster.scheduler_address}"), runner.where
    assert transitions > 0
    ds = runner.dataset
    assert ds.sizes["tp"] == 48
    local = operating_map(case_from_key(key), loads=ds["tp"].values, frequencies=W, table=table_of(key))
    for name in ("impact", "fd_std", "worst_impact", "hysteresis"):
        np.testing.assert_array_equal(ds[name].values, local[name].values, err_msg=name)


def test_the_dashboard_maps_title_names_the_map_drawn_not_the_next_one(om):
    """Served, a status redraw queued before a new map's draw runs after the runner holds the new
    map: the title must still describe the cells shown (it once named the new damping over the
    old cells, and a page read in between saw a map that was never drawn)."""
    from hypoid.components.dashboard import Dashboard

    view = Dashboard(sync_url=False).map_view
    view.runner.param.update(dataset=om, status="done")  # not served: drawn at once
    assert "ζ 0.04 " in view.map.figure.title.text
    newer = om.assign(zeta=0.045)
    with param.parameterized.discard_events(view.runner):
        view.runner.dataset = newer  # held by the runner, its draw still queued
    view.runner.status = "computing 12 loads: rows 3/12"
    assert "ζ 0.04 " in view.map.figure.title.text and "rows 3/12" in view.map.figure.title.text
    view._on_map()  # the queued draw
    assert "ζ 0.045 " in view.map.figure.title.text
    assert set(view.map.cells.data["tp"]) == set(LOADS)
