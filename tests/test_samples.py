"""Stroboscopic samples of every sweep point (#18): p and p' at t = kT over the last K periods
of the steady window, the data of the bifurcation diagram."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.cli import main
from hypoid.numerics.period_table import steps_per_period
from hypoid.numerics.solver_layout import DISTINCT_POINTS, STATUS_DIVERGED
from hypoid.numerics.floquet import iterate_map
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C


@pytest.fixture(scope="module")
def tp099():
    """Tp 0.99 over the paper's range: period 1 and 2 responses, impacts of every kind."""
    return hypoid.sweep(hypoid.LoadCase.from_table(0.99))


def distinct_points(samples: np.ndarray, tol: float = DISTINCT_POINTS) -> int:
    """Stroboscopic points of a sample sequence that differ by more than ``tol (1 + |x|)``."""
    kept: list = []
    for s in samples:
        scale = tol * (1.0 + np.max(np.abs(s)))
        if not any(np.max(np.abs(s - k)) <= scale for k in kept):
            kept.append(s)
    return len(kept)


def test_every_converged_point_has_as_many_distinct_samples_as_its_period(tp099):
    ds = tp099.dataset
    assert ds.sizes["sample"] == 32 and ds["sample_p"].dims == ("direction", "frequency", "sample")
    periods = set()
    for d in tp099.directions:
        b = ds.sel(direction=d)
        for i in range(ds.sizes["frequency"]):
            if int(b.converged[i]):
                pts = np.stack([b.sample_p.values[i], b.sample_v.values[i]], axis=1)
                assert distinct_points(pts) == int(b.period[i]), (d, float(ds.frequency[i]))
                periods.add(int(b.period[i]))
    assert {1, 2} <= periods  # the test covers period-2 points, not only period 1


def test_samples_are_consecutive_period_map_iterates_ending_at_the_end_state(tp099):
    # An independent check of what the samples are: the engine's period map (floquet.iterate_map,
    # the same RK4 discretization) sends each sample to the next one; the last is the end state.
    ds = tp099.dataset
    prm = tp099.case.to_array()
    n_min = tp099.settings.steps_per_period
    tol = tp099.settings.steady_tol
    checked = {True: 0, False: 0}
    for d in tp099.directions:
        b = ds.sel(direction=d)
        for i in range(0, ds.sizes["frequency"], 3):
            if int(b.status[i]) == STATUS_DIVERGED:
                continue
            w = float(ds.frequency[i])
            pts = np.stack([b.sample_p.values[i], b.sample_v.values[i]], axis=1)
            assert np.array_equal(pts[-1], [float(b.end_p[i]), float(b.end_v[i])])
            converged = bool(int(b.converged[i]))
            # a periodic point's samples repeat its orbit: checking one period and one more suffices
            span = int(b.period[i]) + 1 if converged else pts.shape[0] - 1
            for j in range(pts.shape[0] - 1 - span, pts.shape[0] - 1):
                nxt, _, _ = iterate_map(pts[j].copy(), prm, w, steps_per_period(w, n_min), 1,
                                        RK4_A, RK4_B, RK4_C)
                err = np.max(np.abs(nxt - pts[j + 1])) / (1.0 + np.max(np.abs(pts[j + 1])))
                # periodic: within the stroboscopic test's tolerance (times the map's gain);
                # not converged: the very states the loop integrated, to rounding
                assert err <= (1e3 * tol if converged else 1e-12), (d, w, j, err)
            checked[converged] += 1
    assert checked[True] > 50


def test_sample_count_is_a_setting_and_zero_keeps_none():
    case = hypoid.LoadCase.from_table(2.01)
    w = [0.9, 0.95, 1.0]
    five = hypoid.sweep(case, w, samples=5).dataset
    assert five.sizes["sample"] == 5 and list(five["sample"].values) == [-4, -3, -2, -1, 0]
    none = hypoid.sweep(case, w, samples=0).dataset
    assert "sample_p" not in none and "sample" not in none.dims
    # the samples are extra output only: the statistics do not change
    assert np.array_equal(five["fd_std"].values, none["fd_std"].values)
    with pytest.raises(hypoid.ValidationError, match="samples"):
        hypoid.sweep(case, w, samples=-1)


@pytest.mark.parametrize("suffix", [".nc", ".json"])
def test_samples_round_trip_through_netcdf_and_json(tmp_path, suffix):
    r = hypoid.sweep(hypoid.LoadCase.from_table(0.99), np.arange(1.80, 1.90, 0.02), samples=8)
    path = tmp_path / f"s{suffix}"
    r.save(path)
    back = hypoid.SweepResult.load(path).dataset
    for name in ("sample_p", "sample_v"):
        np.testing.assert_array_equal(back[name].values, r.dataset[name].values)
    assert list(back["sample"].values) == list(r.dataset["sample"].values)
    # the per-point table (CSV) leaves the sample dimension out and still reads back
    csv = tmp_path / "s.csv"
    r.save(csv)
    table = hypoid.SweepResult.load(csv)
    assert "sample_p" not in table.dataset and table.dataset.sizes["frequency"] == 5
    assert r.point("up", 1.84)["period"] == int(r.dataset.sel(direction="up").period.values[2])


def test_cli_sweep_samples_option(tmp_path):
    out = tmp_path / "s.nc"
    assert main(["sweep", "--load", "0.99", "--w-min", "1.8", "--w-max", "1.9", "--w-step", "0.05",
                 "--samples", "12", "--output", str(out)]) == 0
    ds = xr.load_dataset(out)
    assert ds.sizes["sample"] == 12 and np.isfinite(ds["sample_p"].values).all()
    p = subprocess.run(["hypoid", "sweep", "--load", "0.99", "--samples", "-3", "--output", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "samples" in p.stderr
