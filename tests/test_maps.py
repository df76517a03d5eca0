"""Boundary map over (Tp, zeta), regime map over (w, Tp), the critical load Tp*, ``hypoid map``."""
from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.analysis.boundary_map import boundary_cell, boundary_map, critical_load, refine_critical_load, run_local
from hypoid.analysis.operating_map import regime_map
from hypoid.cli import main
from hypoid.analysis.jumps import find_jumps

#: A band around the primary resonance keeps the maps cheap; every jump of these loads is in it.
W = hypoid.frequency_grid(0.7, 1.3, 0.01)
TPS = [1.37, 1.7, 2.01, 2.81]
ZETAS = [0.04, 0.08]


@pytest.fixture(scope="module")
def bmap():
    return boundary_map(TPS, ZETAS, W)


@pytest.mark.slow
def test_small_boundary_map_matches_single_case_results_cell_by_cell(bmap):
    assert dict(bmap.sizes)["tp"] == 4 and dict(bmap.sizes)["zeta"] == 2
    for tp in TPS:
        for z in ZETAS:
            r = hypoid.sweep(hypoid.LoadCase.from_table(tp, zeta=z), W)
            a = find_jumps(r)
            cell = bmap.sel(tp=tp, zeta=z)
            assert int(cell["n_jumps"]) == a.n_jumps
            assert int(cell["n_jumps_up"]) == len(a.on_branch("up"))
            assert int(cell["n_jumps_down"]) == len(a.on_branch("down"))
            assert float(cell["max_std"]) == a.max_std
            assert float(cell["max_std_over_fs"]) == a.max_std_over_fs
            assert bool(cell["criterion_jump"]) == a.criterion_jump
            assert bool(cell["contact_loss"]) == a.contact_loss
            assert int(cell["worst_impact"]) == int(r.dataset["impact"].max())
            located = cell["jump_w"].values
            assert list(located[np.isfinite(located)]) == [j.w_located for j in a.jumps]
            kinds = cell["jump_kind"].values
            assert list(kinds[kinds >= 0]) == [0 if j.kind == "softening" else 1 for j in a.jumps]


@pytest.mark.slow
def test_boundary_map_reproduces_the_paper_loads(bmap):
    z = bmap.sel(zeta=0.04)
    assert list(z["n_jumps"].sel(tp=[1.37, 2.01, 2.81]).values) == [2, 1, 0]
    # More damping: fewer or equal jumps and lower amplitude in every cell.
    assert np.all(bmap["n_jumps"].sel(zeta=0.08) <= bmap["n_jumps"].sel(zeta=0.04))
    assert np.all(bmap["max_std"].sel(zeta=0.08) < bmap["max_std"].sel(zeta=0.04))


@pytest.mark.slow
def test_map_between_table_rows_uses_interpolated_mesh_parameters(bmap):
    # Tp 1.7 lies between the 1.37 and 2.01 rows: its case is the interpolated one, and its
    # amplitude sits between its neighbours' (not equal to either).
    case = hypoid.LoadCase.from_table(1.7)
    k_a = case.mesh.k.amplitudes[0]
    assert 0.053 < k_a < 0.137
    cell = boundary_cell(case, W, hypoid.SolverSettings())
    assert cell["max_std"] == float(bmap["max_std"].sel(tp=1.7, zeta=0.04))
    ratio = bmap["max_std_over_fs"].sel(zeta=0.04).values
    assert ratio[0] > ratio[1] > ratio[2]


@pytest.mark.slow
def test_boundary_map_round_trips_through_netcdf(bmap, tmp_path):
    path = tmp_path / "b.nc"
    bmap.to_netcdf(path)
    back = xr.load_dataset(path)
    xr.testing.assert_equal(back, bmap)  # values, dims and coordinates (attributes aside)
    assert back.attrs["title"] == "hypoid boundary map"


def test_critical_load_brackets_and_criterion_crossing():
    # Synthetic map: jumps up to Tp 2 at zeta a, none anywhere at zeta b, all at zeta c.
    ds = xr.Dataset({"n_jumps": (("tp", "zeta"), np.array([[2, 0, 1], [1, 0, 1], [0, 0, 1]])),
                     "max_std_over_fs": (("tp", "zeta"), np.array([[2.0, 0.5, 3.0], [1.5, 0.4, 2.0], [0.5, 0.3, 1.5]]))},
                    coords={"tp": [1.0, 2.0, 3.0], "zeta": [0.01, 0.02, 0.03]})
    star = critical_load(ds)
    assert star["tp_star_lo"].values[0] == 2.0 and star["tp_star_hi"].values[0] == 3.0
    assert star["tp_star"].values[0] == 2.5
    assert star["tp_star_criterion"].values[0] == pytest.approx(2.5)  # 1.5 -> 0.5 crosses 1 halfway
    assert np.isnan(star["tp_star"].values[1]) and star["tp_star_hi"].values[1] == 1.0
    assert np.isnan(star["tp_star"].values[2]) and star["tp_star_lo"].values[2] == 3.0


@pytest.mark.slow
def test_critical_load_at_zeta004_lies_between_tp270_and_tp280():
    """Measured: jumps persist past the STD > Fs criterion's boundary (Tp ~ 2.4) up to Tp 2.7."""
    ds = boundary_map(np.round(np.arange(2.3, 2.95, 0.1), 2), [0.04], hypoid.frequency_grid(0.85, 1.1, 0.01))
    assert float(ds["tp_star_lo"].sel(zeta=0.04)) == 2.7
    assert float(ds["tp_star_hi"].sel(zeta=0.04)) == 2.8
    crit = float(ds["tp_star_criterion"].sel(zeta=0.04))
    assert 2.3 < crit < 2.5
    # Between the criterion's Tp* and the detected one, jumps without STD > Fs:
    between = ds.sel(tp=[2.5, 2.6, 2.7], zeta=0.04)
    assert np.all(between["n_jumps"] > 0) and np.all(between["max_std_over_fs"] < 1)
    # Bisection on Tp narrows the bracket (measured: Tp* ~ 2.72 at zeta 0.04).
    lo, hi = refine_critical_load(0.04, 2.7, 2.8, hypoid.frequency_grid(0.85, 1.1, 0.01), tol_tp=0.02)
    assert 2.7 <= lo < hi <= 2.8 and hi - lo <= 0.02
    assert 2.71 < lo and hi < 2.75


@pytest.mark.slow
def test_regime_map_matches_single_sweeps():
    tps = [0.99, 2.01, 3.27]
    rm = regime_map(tps, 0.04, W)
    assert rm["impact"].dims == ("tp", "direction", "frequency")
    for tp in tps:
        r = hypoid.sweep(hypoid.LoadCase.from_table(tp), W)
        np.testing.assert_array_equal(rm["impact"].sel(tp=tp).values, r.dataset["impact"].values)
        np.testing.assert_array_equal(rm["fd_std"].sel(tp=tp).values, r.dataset["fd_std"].values)
    # The paper: no impact at Tp 3.27, double-sided impacts at 0.99 and 2.01.
    assert np.all(rm["impact"].sel(tp=3.27) == hypoid.ImpactType.N1)
    assert np.any(rm["impact"].sel(tp=0.99) == hypoid.ImpactType.D)


@pytest.mark.slow
def test_runner_is_pluggable_and_thread_count_does_not_change_results():
    seen = []

    def recording_runner(cases, task, progress=None, max_workers=None):
        seen.extend(c.tp for c in cases)
        return run_local(cases, task, progress=progress, max_workers=1)

    w = hypoid.frequency_grid(0.8, 1.0, 0.01)
    serial = boundary_map([2.01, 2.81], [0.04], w, runner=recording_runner)
    parallel = boundary_map([2.01, 2.81], [0.04], w, max_workers=2)
    assert seen == [2.01, 2.81]
    for name in ("n_jumps", "max_std", "jump_w"):
        xr.testing.assert_equal(serial[name], parallel[name])


def test_map_rejects_bad_grids():
    with pytest.raises(hypoid.ValidationError):
        boundary_map([], [0.04], W)
    with pytest.raises(hypoid.ValidationError):
        boundary_map([1.0, 1.0], [0.04], W)
    with pytest.raises(hypoid.ValidationError):
        boundary_map([0.5], [0.04], W)  # outside Table 2 without extrapolate


# -- command line ---------------------------------------------------------------------------------
@pytest.mark.slow
def test_cli_map_boundary_writes_netcdf(tmp_path):
    out = tmp_path / "m.nc"
    assert main(["map", "--tp", "2.01:2.81:2", "--zeta", "0.04:0.08:2", "--w-min", "0.8", "--w-max", "1.1",
                 "--output", str(out)]) == 0
    ds = xr.load_dataset(out)
    assert list(ds["tp"].values) == [2.01, 2.81] and list(ds["zeta"].values) == [0.04, 0.08]
    assert int(ds["n_jumps"].sel(tp=2.01, zeta=0.04)) == 1
    assert int(ds["n_jumps"].sel(tp=2.81, zeta=0.04)) == 0
    assert float(ds["tp_star"].sel(zeta=0.04)) == pytest.approx(2.41)
    assert "tp_star_refined_lo" not in ds


@pytest.mark.slow
def test_cli_map_tp_star_tol_narrows_the_bracket(tmp_path):
    out = tmp_path / "m.nc"
    assert main(["map", "--tp", "2.01:2.81:2", "--zeta", "0.08", "--w-min", "0.85", "--w-max", "1.05",
                 "--tp-star-tol", "0.05", "--output", str(out)]) == 0
    ds = xr.load_dataset(out)
    lo, hi = float(ds["tp_star_refined_lo"].sel(zeta=0.08)), float(ds["tp_star_refined_hi"].sel(zeta=0.08))
    # At zeta 0.08 Tp 2.01 has no jump, so the map gives no bracket and nothing is refined.
    assert int(ds["n_jumps"].sel(tp=2.01, zeta=0.08)) == 0
    assert np.isnan(lo) and hi == 2.01


def test_cli_map_bad_input_exits_2_with_one_line(tmp_path, capsys):
    out = str(tmp_path / "m.nc")
    assert main(["map", "--tp", "2:1:3", "--output", out]) == 2
    assert main(["map", "--tp", "1:2:x", "--output", out]) == 2
    assert main(["map", "--regime", "--tp", "1:2:2", "--zeta", "0.02:0.04:2", "--output", out]) == 2
    assert main(["map", "--tp", "1:2:2", "--output", str(tmp_path / "m.json")]) == 2
    assert main(["map", "--tp", "1:2:2", "--zeta", "0", "--output", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("error:") for line in err)


@pytest.mark.slow
def test_console_script_hypoid_map_regime(tmp_path):
    exe = shutil.which("hypoid")
    assert exe is not None
    out = tmp_path / "r.nc"
    proc = subprocess.run([exe, "map", "--regime", "--tp", "2.01:3.27:2", "--w-min", "0.8", "--w-max", "1.1",
                           "--progress", "--output", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "regime map" in proc.stderr
    ds = xr.load_dataset(out)
    up = ds["impact"].sel(tp=2.01, direction="up")
    # Paper Figures 8/9 at Tp 2.01: the up sweep is N1 at 0.90 and double-sided at 0.95.
    assert int(up.sel(frequency=0.9)) == hypoid.ImpactType.N1
    assert int(up.sel(frequency=0.95)) == hypoid.ImpactType.D
    assert np.all(ds["impact"].sel(tp=3.27) == hypoid.ImpactType.N1)
