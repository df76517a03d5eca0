"""Parameter studies: local vs dask (real worker processes), a worker killed mid-study,
interrupt + resume (API and command line), Monte Carlo scatter, config validation."""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.analysis import boundary_map as boundary
from hypoid.studies.backends import DaskBackend, LocalBackend, make_runner
from hypoid.cli import main
from hypoid.studies.study import Study, build_case, run_study
from hypoid.studies.config import MAX_CONFIG_BYTES, load_config, study_from_config
from hypoid.studies.store import CellStore

distributed = pytest.importorskip("distributed")

#: A band around the primary resonance: every cell has its jumps in it and costs well under 1 s.
W = hypoid.frequency_grid(0.8, 1.2, 0.02)
TPS = [1.37, 1.7, 2.01]
ZETAS = [0.04, 0.08]
CONFIG = {"task": "jumps", "frequencies": {"w_min": 0.8, "w_max": 1.2, "w_step": 0.02},
          "grid": {"tp": TPS, "zeta": ZETAS}}


def assert_bitwise_equal(a: xr.Dataset, b: xr.Dataset, ignore_attrs=()) -> None:
    """Same variables, coordinates, dtypes and bytes (NaN payloads included); attrs aside from
    the creation time (and ``ignore_attrs``)."""
    assert set(a.data_vars) == set(b.data_vars)
    assert set(a.coords) == set(b.coords)
    for k in list(a.data_vars) + list(a.coords):
        assert a[k].dims == b[k].dims, k
        assert a[k].dtype == b[k].dtype, k
        assert a[k].values.tobytes() == b[k].values.tobytes(), k
    drop = {"created", *ignore_attrs}
    assert {k: v for k, v in a.attrs.items() if k not in drop} == {k: v for k, v in b.attrs.items() if k not in drop}


@pytest.fixture(scope="module")
def study() -> Study:
    return study_from_config(CONFIG)


@pytest.fixture(scope="module")
def local_ds(study, tmp_path_factory) -> xr.Dataset:
    """The reference: the study on local threads, uninterrupted."""
    run = run_study(study, tmp_path_factory.mktemp("local") / "store")
    assert sorted(run.computed) == list(range(study.n_cells)) and run.reused == 0
    return run.dataset


@pytest.fixture(scope="module")
def client():
    """One real LocalCluster of 2 single-threaded worker *processes* for the module, always closed."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as c:
        yield c


def _ready(client, n: int = 2):
    client.wait_for_workers(n, timeout=120)
    return client


# -- the study is the map's computation ----------------------------------------------------------
@pytest.fixture(scope="module")
def bmap():
    return boundary.boundary_map(TPS, ZETAS, W)


def test_grid_study_over_tp_zeta_equals_boundary_map_bitwise(local_ds, bmap):
    assert dict(local_ds.sizes) == {"tp": 3, "zeta": 2, "jump": bmap.sizes["jump"]}
    assert np.all(local_ds["done"].values == 1)
    for k in ("n_jumps", "n_jumps_up", "n_jumps_down", "max_std", "max_std_over_fs", "fs", "worst_impact",
              "criterion_jump", "contact_loss", "not_converged", "jump_w", "jump_branch", "jump_kind"):
        assert local_ds[k].dtype == bmap[k].dtype, k
        assert local_ds[k].values.tobytes() == bmap[k].values.tobytes(), k
    # not a degenerate study: the cells differ and some have jumps
    assert local_ds["n_jumps"].values.max() >= 1 and np.unique(local_ds["max_std"].values).size == 6


# -- local vs dask ------------------------------------------------------------------------------
def test_dask_study_on_worker_processes_equals_local_bitwise(study, local_ds, client, tmp_path):
    pids = set(_ready(client).run(os.getpid).values())
    assert os.getpid() not in pids and len(pids) == 2  # really other processes
    run = run_study(study, tmp_path / "store", backend=DaskBackend(client=client))
    assert sorted(run.computed) == list(range(study.n_cells))
    assert_bitwise_equal(run.dataset, local_ds)


def test_cli_on_an_existing_scheduler_with_batched_tasks_equals_local_bitwise(study, local_ds, client, tmp_path):
    # `hypoid study --backend dask --scheduler ADDR`: its own Client to a running cluster, closed after.
    cfg = tmp_path / "study.json"
    cfg.write_text(json.dumps({**CONFIG, "run": {"batch": 4}}))  # 2 tasks: 4 cells + 2 cells
    assert [len(b) for b in dataclasses.replace(study, batch=4).batches(range(study.n_cells))] == [4, 2]
    out = tmp_path / "out.nc"
    address = _ready(client).scheduler.address
    assert main(["study", "--config", str(cfg), "-o", str(out), "--backend", "dask", "--scheduler", address,
                 "--no-progress"]) == 0
    ds = xr.load_dataset(out)
    assert_bitwise_equal(ds, local_ds, ignore_attrs=["study_json"])  # it records the batch size
    assert ds.attrs["study_fingerprint"] == local_ds.attrs["study_fingerprint"]
    assert not (tmp_path / "out.nc.cells").exists()


def test_boundary_map_with_the_dask_runner_equals_the_local_map(bmap, client):
    ds = boundary.boundary_map(TPS, ZETAS, W, runner=make_runner("dask", client=_ready(client)))
    for k in bmap.data_vars:
        assert ds[k].values.tobytes() == bmap[k].values.tobytes(), k


def test_hypoid_map_on_the_dask_backend_equals_the_local_map(client, tmp_path):
    out = tmp_path / "map.nc"
    assert main(["map", "--tp", "1.37:2.01:2", "--zeta", "0.04:0.08:2", "--w-min", "0.8", "--w-max", "1.2",
                 "--w-step", "0.02", "--backend", "dask", "--scheduler", _ready(client).scheduler.address,
                 "-o", str(out)]) == 0
    ds = xr.load_dataset(out)
    ref = boundary.boundary_map([1.37, 2.01], [0.04, 0.08], W)
    for k in ref.data_vars:
        assert ds[k].values.tobytes() == ref[k].values.tobytes(), k
    assert main(["map", "--tp", "2.01", "--scheduler", "tcp://127.0.0.1:1", "-o", str(out)]) == 2  # needs dask


# -- a worker dies ------------------------------------------------------------------------------
def test_worker_killed_mid_study_completes_and_equals_local(study, local_ds, client, tmp_path):
    pids = _ready(client).run(os.getpid)  # worker address -> pid
    killed = {}

    def kill_a_busy_worker(i):
        if killed:
            return
        # A worker with a cell in progress: SIGKILL it, losing that cell's work mid-computation.
        for addr, keys in client.processing().items():
            if keys and addr in pids:
                os.kill(pids[addr], signal.SIGKILL)
                killed.update(addr=addr, pid=pids[addr], keys=list(keys))
                return

    run = run_study(study, tmp_path / "store", backend=DaskBackend(client=client), on_cell=kill_a_busy_worker)
    assert killed, "no worker was busy after the first cell: the test did not kill anything"
    assert len(run.computed) == study.n_cells  # every cell arrived exactly once
    assert_bitwise_equal(run.dataset, local_ds)
    # the nanny replaced the dead process
    new = _ready(client).run(os.getpid)
    assert killed["pid"] not in new.values()


def _allowed_failures(n=None, dask_scheduler=None) -> int:
    """On the scheduler: its ``allowed_failures`` before, set to ``n`` unless None."""
    before = dask_scheduler.allowed_failures
    if n is not None:
        dask_scheduler.allowed_failures = n
    return before


def test_task_the_scheduler_gives_up_on_is_resubmitted(study, local_ds, client, tmp_path):
    # allowed-failures = 0 (on the module's scheduler, for this test only): the first worker death
    # marks its tasks KilledWorker at once (the scheduler's own rescheduling exhausted), so only
    # the backend's resubmission can finish.
    c = _ready(client)
    before = c.run_on_scheduler(_allowed_failures, 0)
    try:
        assert c.run_on_scheduler(_allowed_failures) == 0
        pids = c.run(os.getpid)
        backend = DaskBackend(client=c)
        killed = []

        def kill_once(i):
            for addr, keys in c.processing().items():
                if not killed and keys and addr in pids:
                    os.kill(pids[addr], signal.SIGKILL)
                    killed.append(addr)

        run = run_study(study, tmp_path / "store", backend=backend, on_cell=kill_once)
    finally:
        c.run_on_scheduler(_allowed_failures, before)
    assert killed and backend.resubmitted >= 1
    assert_bitwise_equal(run.dataset, local_ds)


# -- interrupt and resume -----------------------------------------------------------------------
class Stop(Exception):
    pass


@pytest.fixture
def counted_cells(monkeypatch):
    """Count real engine calls (boundary_cell) made by the local backend's threads."""
    calls = []
    lock = threading.Lock()
    real = boundary.boundary_cell

    def counting(case, *a, **kw):
        out = real(case, *a, **kw)
        with lock:
            calls.append((case.tp, case.zeta))
        return out

    monkeypatch.setattr(boundary, "boundary_cell", counting)
    return calls


def test_interrupted_study_resumes_without_recomputing_finished_cells(study, local_ds, counted_cells, tmp_path):
    store = tmp_path / "store"
    k = 2

    def stop_after_k(i):
        if len(CellStore(store, study.n_cells).done()) >= k:
            raise Stop

    with pytest.raises(Stop):
        run_study(study, store, backend=LocalBackend(2), on_cell=stop_after_k)
    saved = CellStore(store, study.n_cells).done()
    assert len(saved) == k
    stamps = {i: os.stat(CellStore(store, study.n_cells).cell_path(i)).st_mtime_ns for i in saved}
    # a plain rerun refuses to overwrite finished work
    with pytest.raises(hypoid.ValidationError, match="resume"):
        run_study(study, store)
    counted_cells.clear()
    run = run_study(study, store, resume=True)
    assert run.reused == k and sorted(run.computed) == sorted(set(range(study.n_cells)) - saved)
    assert len(counted_cells) == study.n_cells - k  # the engine ran only for the unfinished cells
    cells = study.cells()
    assert {(c["tp"], c["zeta"]) for c in (cells[i] for i in saved)}.isdisjoint(counted_cells)
    assert {i: os.stat(CellStore(store, study.n_cells).cell_path(i)).st_mtime_ns for i in saved} == stamps
    assert_bitwise_equal(run.dataset, local_ds)


def test_resume_refuses_a_store_of_another_study(study, tmp_path):
    store = tmp_path / "store"
    CellStore.open(store, study)
    other = study_from_config({**CONFIG, "grid": {"tp": TPS, "zeta": [0.04, 0.09]}})
    with pytest.raises(hypoid.ValidationError, match="different study"):
        run_study(other, store, resume=True)


def _hypoid(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "hypoid.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_cli_sigterm_then_resume_equals_uninterrupted_and_skips_finished_cells(local_ds, tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text('task = "jumps"\n[frequencies]\nw_min = 0.8\nw_max = 1.2\nw_step = 0.02\n'
                   f'[grid]\ntp = {TPS}\nzeta = {ZETAS}\n')
    out, store = tmp_path / "out.nc", tmp_path / "store"
    args = ["study", "--config", str(cfg), "--output", str(out), "--store", str(store), "--workers", "1",
            "--keep-store"]
    proc = _hypoid(*args)
    deadline = time.monotonic() + 120
    while not (store.is_dir() and any(p.name.startswith("cell-") for p in store.iterdir())):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "--resume" in err
    assert not out.exists()
    done = sorted(int(p.stem[5:]) for p in store.glob("cell-*.npz"))
    assert 1 <= len(done) < 6, done
    stamps = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("cell-*.npz")}

    proc = _hypoid(*args, "--resume")
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert f"resuming: {len(done)} done, {6 - len(done)} to compute" in err
    assert f"computed {6 - len(done)} cells, reused {len(done)}" in err
    assert {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("cell-*.npz") if p.name in stamps} \
        == stamps  # finished cells were not rewritten
    assert_bitwise_equal(xr.load_dataset(out), local_ds)


# -- Monte Carlo ---------------------------------------------------------------------------------
MC = {"case": {"tp": 2.01}, "frequencies": {"w_min": 0.8, "w_max": 1.2, "w_step": 0.02},
      "samples": {"n": 4, "seed": 11, "scatter": {"k_a1": {"dist": "normal", "sd": 0.01},
                                                   "eta": {"dist": "uniform", "half_width": 0.05, "relative": True}}}}


def test_monte_carlo_study_draws_reproducible_cases_and_summarises_them(tmp_path):
    s = study_from_config(MC)
    assert s.cells() == study_from_config(json.loads(json.dumps(MC))).cells()  # same seed, same cases
    other = study_from_config({**MC, "samples": {**MC["samples"], "seed": 12}})
    assert s.cells() != other.cells()
    nominal = hypoid.LoadCase.from_table(2.01)
    eta = np.array([c["eta"] for c in s.cells()])
    assert np.all(np.abs(eta / nominal.mesh.eta - 1) <= 0.05) and np.unique(eta).size == 4
    ds = run_study(s, tmp_path / "store").dataset
    assert ds.sizes["sample"] == 4
    np.testing.assert_array_equal(ds["eta"].values, eta)
    # each sample is the case built from its drawn values, computed by the engine
    c0 = build_case(s.cells()[0], s.base)
    assert c0.mesh.k.amplitudes[0] == ds["k_a1"].values[0] and c0.mesh.eta == ds["eta"].values[0]
    assert c0.mesh.e.to_dict() == nominal.mesh.e.to_dict()  # unscattered quantities keep the table's values
    ref = boundary.boundary_cell(c0, W, hypoid.SolverSettings())
    assert ds["max_std_over_fs"].values[0] == ref["max_std_over_fs"] and ds["n_jumps"].values[0] == ref["n_jumps"]
    assert np.unique(ds["max_std_over_fs"].values).size == 4
    # the distributions
    assert int(ds["n_jumps_count"].sum()) == 4
    assert list(ds["n_jumps_count"].values) == list(np.bincount(ds["n_jumps"].values.astype(int)))
    np.testing.assert_array_equal(ds["max_std_over_fs_quantiles"].values,
                                  np.quantile(ds["max_std_over_fs"].values, ds["quantile"].values))
    assert float(ds["jump_probability"]) == np.mean(ds["n_jumps"].values > 0)


def test_sweep_task_over_a_harmonic_amplitude_keeps_the_branches_and_writes_zarr(tmp_path):
    cfg = {"task": "sweep", "case": {"tp": 2.01}, "frequencies": {"values": [0.9, 0.95, 1.0]},
           "grid": {"e_a1": [0.3, 0.49]}}
    (tmp_path / "s.json").write_text(json.dumps(cfg))
    assert main(["study", "--config", str(tmp_path / "s.json"), "-o", str(tmp_path / "s.zarr"), "--no-progress"]) == 0
    ds = xr.open_zarr(tmp_path / "s.zarr").load()
    assert ds["fd_std"].dims == ("e_a1", "direction", "frequency")
    for j, ea in enumerate([0.3, 0.49]):
        case = hypoid.LoadCase.from_table(2.01)
        case = case.copy(e=([ea], case.mesh.e.phases))
        ref = boundary.regime_cell(case, np.array([0.9, 0.95, 1.0]), hypoid.SolverSettings())
        assert ds["fd_std"].values[j].tobytes() == ref["fd_std"].tobytes()
        assert ds["impact"].values[j].tobytes() == ref["impact"].tobytes()
    assert not (tmp_path / "s.zarr.cells").exists()  # consolidated, store removed


# -- config validation ---------------------------------------------------------------------------
@pytest.mark.parametrize("cfg, field", [
    ({"grid": {"tp": [1.37]}, "samples": {"n": 2}}, "grid"),
    ({}, "grid"),
    ({"grid": {"bogus": [1]}}, "grid.bogus"),
    ({"grid": {"k_b1": [1]}}, "grid.k_b1"),
    ({"grid": {"zeta": [0.04, "x"]}}, "grid.zeta[1]"),
    ({"grid": {"zeta": [0.04, 0.04]}}, "grid.zeta"),
    ({"grid": {"zeta": {"lo": 0.1, "hi": 0.0, "n": 3}}}, "grid.zeta.hi"),
    ({"grid": {"zeta": {"lo": 0.01, "hi": 0.1}}}, "grid.zeta.n"),
    ({"grid": {"tp": {"lo": 1, "hi": 3, "n": 200}, "zeta": {"lo": 0.01, "hi": 0.2, "n": 200}}}, "grid"),
    ({"grid": {"zeta": [0.04]}, "solver": {"steps_per_period": 3}}, "solver.steps_per_period"),
    ({"grid": {"zeta": [0.04]}, "solver": {"nope": 1}}, "solver.nope"),
    ({"grid": {"zeta": [0.04]}, "task": "dance"}, "task"),
    ({"grid": {"zeta": [0.04]}, "colour": "red"}, "colour"),
    ({"grid": {"zeta": [0.04]}, "run": {"batch": 0}}, "run.batch"),
    ({"grid": {"zeta": [0.04]}, "jumps": {"tol": -1}}, "jumps.tol"),
    ({"grid": {"zeta": [0.04]}, "case": {"tp": 9.0}}, "tp"),
    ({"grid": {"k_a1": [0.5, 1.2]}}, "grid.k_a1[1]: k.amplitudes"),
    ({"samples": {"n": 3, "scatter": {"k_a1": {"sd": -0.1}}}}, "samples.scatter.k_a1.sd"),
    ({"samples": {"n": 3, "scatter": {"k_a1": {"dist": "cauchy", "sd": 0.1}}}}, "samples.scatter.k_a1.dist"),
    ({"samples": {"n": 3, "scatter": {"k_a1": {"dist": "uniform", "sd": 0.1}}}}, "samples.scatter.k_a1.sd"),
    ({"samples": {"scatter": {"k_a1": {"sd": 0.1}}}}, "samples.n"),
    ({"samples": {"n": 50, "seed": 0, "scatter": {"k_a1": {"sd": 0.6}}}}, "samples["),
])
def test_bad_configs_are_rejected_naming_the_field(cfg, field):
    with pytest.raises(hypoid.ValidationError) as err:
        study_from_config(cfg)
    assert str(err.value).startswith(field) or err.value.field.startswith(field), str(err.value)


def test_config_files_toml_json_huge_and_malformed(study, tmp_path, capsys):
    toml = tmp_path / "a.toml"
    toml.write_text('task = "jumps"\n[frequencies]\nw_min = 0.8\nw_max = 1.2\nw_step = 0.02\n'
                    f'[grid]\ntp = {TPS}\nzeta = {{lo = 0.04, hi = 0.08, n = 2}}\n')
    js = tmp_path / "a.json"
    js.write_text(json.dumps(CONFIG))
    assert study_from_config(load_config(toml)).fingerprint() == study_from_config(load_config(js)).fingerprint() \
        == study.fingerprint() == study_from_config(study.to_config()).fingerprint()
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\ntp = 1")
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps({"grid": {"tp": [2.01]}, "pad": "x" * MAX_CONFIG_BYTES}))
    for path, msg in ((bad, "not valid TOML"), (huge, "at most"), (tmp_path / "none.toml", "does not exist"),
                      (tmp_path / "a.yaml", ".json or .toml")):
        with pytest.raises(hypoid.ValidationError, match=msg):
            load_config(path)
        assert main(["study", "--config", str(path), "-o", str(tmp_path / "o.nc")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: config:"), err
    assert main(["study", "--config", str(js), "-o", str(tmp_path / "o.csv")]) == 2
    assert main(["study", "--config", str(js), "-o", str(tmp_path / "o.nc"), "--scheduler", "tcp://x:1"]) == 2
    assert main(["study", "--config", str(js), "-o", str(tmp_path / "o.nc"), "--workers", "0"]) == 2
    capsys.readouterr()
