"""Basins of attraction at Tp 0.99, w = 1.84 (#18): the hidden period-2 rattle and the sweeps'
response coexist, and each attracts a part of the initial states."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.analysis.basins import basins, find_attractors
from hypoid.numerics.attraction import DIVERGED

CASE = hypoid.LoadCase.from_table(0.99)
W = 1.84


@pytest.fixture(scope="module")
def attractors():
    return find_attractors(CASE, W)


@pytest.fixture(scope="module")
def coarse(attractors):
    return basins(CASE, W, grid=40, attractors=attractors)


def test_attractors_are_the_hidden_rattle_and_the_sweeps_response(attractors):
    hidden = [a for a in attractors if a.n_periods == 2 and a.impact == "D" and a.fd_std > 10]
    swept = [a for a in attractors if "sweep" in a.source]
    assert hidden and swept and all(a.mu_max < 1 for a in attractors)
    # the hidden one is not what a sweep reaches (its Fd STD is far above every swept one)
    assert hidden[0].fd_std > 2 * max(a.fd_std for a in swept)
    # each attractor's points are a closed orbit of the engine's period map
    for a in attractors:
        x, _ = hypoid.analysis.orbits.period_map(CASE, W, a.points[0], a.n_periods)
        assert np.max(np.abs(x - a.points[0])) < 1e-8 * (1 + np.max(np.abs(x)))


def test_each_coexisting_attractor_has_a_non_empty_basin(coarse, attractors):
    labels = coarse["basin"].values
    assert coarse.sizes["attractor"] == len(attractors) >= 2
    for k in range(len(attractors)):
        assert (labels == k).sum() > 0, attractors[k]
    assert np.isclose(coarse["fraction"].sum() + coarse.attrs["fraction_other"]
                      + coarse.attrs["fraction_diverged"], 1.0)
    assert not (labels == DIVERGED).any()


def test_a_sample_of_cells_reaches_the_same_attractor_with_dopri5(coarse, attractors):
    # Independent integrator (adaptive Dormand-Prince with located switches): start at a sample
    # of cells inside each basin (all four neighbours share the label, so a cell on the boundary,
    # where two integrators may legitimately part, is not the judge) and compare the response.
    labels = coarse["basin"].values
    rng = np.random.default_rng(18)
    inner = np.zeros_like(labels, dtype=bool)
    inner[1:-1, 1:-1] = ((labels[1:-1, 1:-1] == labels[:-2, 1:-1]) & (labels[1:-1, 1:-1] == labels[2:, 1:-1])
                         & (labels[1:-1, 1:-1] == labels[1:-1, :-2]) & (labels[1:-1, 1:-1] == labels[1:-1, 2:]))
    checked = 0
    for k, a in enumerate(attractors):
        idx = np.argwhere(inner & (labels == k))
        for i, j in idx[rng.choice(len(idx), size=min(3, len(idx)), replace=False)]:
            x0 = (float(coarse.p0[i]), float(coarse.v0[j]))
            sim = hypoid.simulate(CASE, W, x0=x0, periods=a.n_periods, method="dopri5", max_periods=4000)
            assert sim.period == a.n_periods and sim.impact.name == a.impact, (k, x0)
            assert sim.stats["fd_std"] == pytest.approx(a.fd_std, rel=1e-3), (k, x0)
            checked += 1
    assert checked >= 2 * len(attractors) - 1


def test_early_capture_labels_every_cell_as_the_plain_tolerance_does(coarse, attractors):
    # The checked ellipses stop a start long before it is within the plain tolerance; the
    # attractor each start reaches must be the same (here on every cell of a 24 x 24 grid).
    early = basins(CASE, W, grid=24, attractors=attractors)
    plain = basins(CASE, W, grid=24, attractors=attractors, early_capture=False)
    np.testing.assert_array_equal(early["basin"].values, plain["basin"].values)
    assert early["periods"].values.mean() < 0.5 * plain["periods"].values.mean()
    # every radius is at least the plain tolerance, the large ones are well above it
    radius = early["capture_radius"].values
    assert np.nanmax(radius) > 100 * np.nanmin(plain["capture_radius"].values)


@pytest.mark.slow
@pytest.mark.timeout(900)  # 50,000 start states: well under a minute with early capture
def test_basin_fractions_are_stable_under_grid_refinement(attractors):
    f100 = basins(CASE, W, grid=100, attractors=attractors)
    f200 = basins(CASE, W, grid=200, attractors=attractors)
    np.testing.assert_allclose(f200["fraction"].values, f100["fraction"].values, atol=0.03)
    assert abs(f200.attrs["fraction_other"] - f100.attrs["fraction_other"]) <= 0.03


def test_basins_reject_bad_input(attractors):
    with pytest.raises(hypoid.ValidationError, match="grid"):
        basins(CASE, W, grid=1, attractors=attractors)
    with pytest.raises(hypoid.ValidationError, match="p_range"):
        basins(CASE, W, grid=4, p_range=(2, 1), attractors=attractors)
    with pytest.raises(hypoid.ValidationError, match="case"):
        basins("0.99", W)


def test_cli_basins_writes_netcdf_and_rejects_bad_input_in_one_line(tmp_path):
    out = tmp_path / "b.nc"
    p = subprocess.run(["hypoid", "basins", "--load", "0.99", "--w", "1.84", "--grid", "12", "--output", str(out)],
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr
    ds = xr.load_dataset(out)
    assert ds["basin"].shape == (12, 12) and ds.sizes["attractor"] >= 2
    assert "period" in p.stderr or "periodic" in p.stderr
    base = ["hypoid", "basins", "--load", "0.99", "--w", "1.84"]
    for extra, msg in ((["--grid", "1", "--output", str(out)], "--grid"),
                       (["--output", str(tmp_path / "b.csv")], "--output"),
                       (["--p-range", "2", "1", "--output", str(out)], "--p-range"),
                       (["--max-periods", "0", "--output", str(out)], "--max-periods")):
        q = subprocess.run(base + extra, capture_output=True, text=True, timeout=120)
        assert q.returncode == 2 and len(q.stderr.strip().splitlines()) == 1 and msg in q.stderr, (extra, q.stderr)


@pytest.mark.slow
def test_dask_backend_gives_the_same_basins(attractors):
    from hypoid.studies.backends import make_runner

    local = basins(CASE, W, grid=16, attractors=attractors)
    dask = basins(CASE, W, grid=16, attractors=attractors, runner=make_runner("dask", workers=2))
    np.testing.assert_array_equal(dask["basin"].values, local["basin"].values)


def test_cli_reads_negative_range_values():
    # ranges around an attractor are mostly negative on one side; a single-valued option keeps
    # its joining (``--w -1`` -> ``--w=-1``), a two-valued one is left to argparse
    from hypoid.cli.main import build_parser, join_negative_values, multi_value_options

    parser = build_parser()
    argv = ["basins", "--load", "0.99", "--w", "-1", "--p-range", "-24.174562245", "-1", "--v-range", "-3", "2.5",
            "--output", "b.nc"]
    args = parser.parse_args(join_negative_values(argv, multi_value_options(parser)))
    assert args.p_range == [-24.174562245, -1.0] and args.v_range == [-3.0, 2.5] and args.w == -1.0
