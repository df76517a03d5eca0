"""Periodic orbits: shooting, the exact monodromy of the RK4 map, Floquet stability, continuation."""
from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import quad, solve_ivp

import hypoid
from helpers import paper_branches
from hypoid.cli import main
from hypoid.numerics.contact_shortcut import affine_period_map
from hypoid.numerics.equation import coefficients, static_state
from hypoid.numerics.floquet import iterate_map
from hypoid.numerics.impact import ImpactType
from hypoid.numerics.period_stats import NPS
from hypoid.numerics.period_table import build_affine_maps, steps_per_period, tabulate
from hypoid.numerics.rk4 import NO_JACOBIAN, rk4_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C
from hypoid.analysis.continuation import Continuation, compute_branches, crossing_functions
from hypoid.analysis.jumps import find_jumps
from hypoid.analysis.orbits import ShootingError, period_map, shoot

TP201 = hypoid.LoadCase.from_table(2.01, zeta=0.04)
TP327 = hypoid.LoadCase.from_table(3.27, zeta=0.04)
TP099 = hypoid.LoadCase.from_table(0.99, zeta=0.04)
#: Tp 2.01, zeta 0.04 over 0.8..1.1: the two folds (as recorded in tests/test_branch_overlay.py)
FOLDS_2_01 = (0.885141, 0.930983)


def sweep_point(case, w, settings=None, w_from=None):
    """The sweep's steady state at ``w`` (reached by sweeping from ``w_from``)."""
    grid = [w] if w_from is None else np.round(np.linspace(w_from, w, 1 + int(round(abs(w - w_from) / 0.01))), 10)
    direction = "up" if w_from is None or w_from <= w else "down"
    ds = hypoid.sweep(case, grid, direction=direction, settings=settings).dataset
    pt = ds.sel(direction=direction, frequency=w, method="nearest")
    return np.array([float(pt.end_p), float(pt.end_v)]), pt


@pytest.fixture(scope="module")
def branches_201():
    return paper_branches(2.01, 0.8, 1.1)  # TP201's branches, shared with other modules


# -- the period map and its Jacobian ------------------------------------------------------------
def test_period_map_is_the_engine_map_bit_for_bit_on_an_impacting_orbit():
    w = 0.95
    x0, pt = sweep_point(TP201, w, w_from=1.1)  # down branch: double-sided impacts
    assert ImpactType(int(pt.impact)) == ImpactType.D
    prm = TP201.to_array()
    n = steps_per_period(w, 256)
    x, _, switches = iterate_map(x0, prm, w, n, 1, RK4_A, RK4_B, RK4_C)
    h = 2 * np.pi / w / n
    xr_ = x0.copy()
    rk4_period(xr_, prm, w, h, tabulate(w, prm, n), np.zeros((3, n, 6)), np.zeros(3, np.int64), 0.0,
               RK4_A, RK4_B, RK4_C, np.empty(NPS), np.zeros((0, 3)), 0, NO_JACOBIAN)
    assert switches == 4
    assert np.array_equal(x, xr_)


@pytest.mark.parametrize("w,impact", [(0.95, ImpactType.D), (1.0, ImpactType.S1)])
def test_monodromy_matches_finite_differences_across_contact_switches(w, impact):
    orbit = shoot(TP201, w, x0=sweep_point(TP201, w, w_from=1.1)[0])
    assert orbit.impact == impact and orbit.switches_per_period >= 2
    eps = 1e-5
    fd = np.empty((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = eps
        fd[:, j] = (period_map(TP201, w, orbit.x + d)[0] - period_map(TP201, w, orbit.x - d)[0]) / (2 * eps)
    # the switch correction is O(2 zeta c) ~ 0.1 per switch; the agreement is 1e-9-ish
    assert np.max(np.abs(fd - orbit.monodromy)) < 2e-8


# -- the linear regime --------------------------------------------------------------------------
@pytest.mark.parametrize("w", [0.6, 1.5])
def test_linear_regime_orbit_equals_sweep_and_multipliers_equal_the_linear_system(w):
    settings = hypoid.SolverSettings(contact_shortcut=False, steady_tol=1e-12, max_periods=5000)
    x_sweep, pt = sweep_point(TP327, w, settings=settings)
    orbit = shoot(TP327, w, x0=static_state(TP327.to_array()))  # affine map: one Newton step
    assert orbit.impact == ImpactType.N1 and orbit.p_min > 1.0 and orbit.switches_per_period == 0
    assert len(orbit.newton_residuals) == 2 and orbit.newton_residuals[-1] < 1e-12
    assert np.max(np.abs(orbit.x - x_sweep)) < 1e-8 * (1 + np.max(np.abs(x_sweep)))
    assert orbit.fd_std == pytest.approx(float(pt.fd_std), rel=1e-8)
    assert orbit.fd_mean == pytest.approx(float(pt.fd_mean), rel=1e-10)
    assert orbit.stable

    prm, zeta, T = TP327.to_array(), TP327.zeta, 2 * np.pi / w

    # independent 1: the variational (= homogeneous linear) system x' = A(t) x by DOP853
    def rhs(t, y):
        c = coefficients(t, w, prm)[0]
        return (np.array([[0.0, 1.0], [-c, -2 * zeta * c]]) @ y.reshape(2, 2)).ravel()

    sol = solve_ivp(rhs, (0, T), np.eye(2).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    mu_ode = np.sort_complex(np.linalg.eigvals(sol.y[:, -1].reshape(2, 2)))
    mu = np.sort_complex(orbit.multipliers)
    assert np.max(np.abs(mu - mu_ode)) < 1e-7  # RK4 with 256+ steps: ~1e-8
    # Liouville: det = exp(-2 zeta int c dt)
    det = np.exp(-2 * zeta * quad(lambda t: coefficients(t, w, prm)[0], 0, T, epsabs=1e-13)[0])
    assert np.prod(mu).real == pytest.approx(det, rel=1e-7)

    # independent 2: the engine's product of the drive-contact affine step maps
    n = steps_per_period(w, 256)
    maps = np.zeros((n, 6))
    build_affine_maps(tabulate(w, prm, n), T / n, 1, prm, RK4_A, RK4_B, RK4_C, maps)
    a00, a01, a10, a11, *_ = affine_period_map(maps)
    assert np.max(np.abs(orbit.monodromy - np.array([[a00, a01], [a10, a11]]))) < 1e-13


# -- Newton -------------------------------------------------------------------------------------
def test_newton_converges_quadratically_on_an_impacting_orbit():
    # S1 at w = 1: the map is smooth near the orbit (two transversal switches per period)
    x_sweep, _ = sweep_point(TP201, 1.0, w_from=0.95)
    orbit = shoot(TP201, 1.0, x0=x_sweep + np.array([0.05, -0.05]))
    r = orbit.newton_residuals
    assert orbit.impact == ImpactType.S1 and 4 <= len(r) <= 6 and r[-1] < 1e-11 * (1 + max(abs(orbit.x)))
    # measured: 7.1e-2, 1.0e-3, 2.5e-7, 1.2e-14: r_{k+1} ~ 0.2 r_k^2
    for a, b in zip(r, r[1:]):
        if b > 1e-13:
            assert b <= 2.0 * a * a
    assert np.max(np.abs(orbit.x - x_sweep)) < 1e-8 * (1 + max(abs(x_sweep)))


def test_shooting_rejects_bad_input_and_reports_failure():
    with pytest.raises(hypoid.ValidationError):
        shoot(TP201, -1.0)
    with pytest.raises(hypoid.ValidationError):
        shoot(TP201, 1.0, n_periods=0)
    with pytest.raises(ShootingError):
        shoot(TP201, 1.0, x0=np.array([1e9, 1e9]), max_iter=2)


# -- Floquet classification ---------------------------------------------------------------------
def _rot(mod, ang):
    return mod * np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])


@pytest.mark.parametrize("ja,jb,kind", [
    (np.diag([0.9, 0.5]), np.diag([1.1, 0.5]), "fold"),
    (np.diag([-0.9, 0.5]), np.diag([-1.1, 0.5]), "period_doubling"),
    (_rot(0.95, 1.0), _rot(1.05, 1.0), "torus"),
    (np.diag([0.5, 0.4]), np.diag([0.7, -0.2]), None),
    (_rot(0.7, 1.0), _rot(0.9, 2.0), None),
])
def test_multiplier_crossings_are_classified(ja, jb, kind):
    assert Continuation._crossing(ja, jb) == kind
    assert Continuation._crossing(jb, ja) == kind
    f, p, t, cplx = crossing_functions(ja)
    mu = np.linalg.eigvals(ja)
    assert f == pytest.approx(np.prod(mu - 1).real) and p == pytest.approx(np.prod(mu + 1).real)


# -- continuation -------------------------------------------------------------------------------
def test_continuation_finds_unstable_branch_and_folds_bracketing_hysteresis(branches_201):
    bs = branches_201
    assert len(bs.branches) == 1  # one S-shaped curve joins both stable branches
    br = bs.branches[0]
    folds = bs.folds()
    assert len(folds) == 2 and [b.type for b in bs.bifurcations] == ["fold", "fold"]
    lo, hi = folds
    for b in bs.bifurcations:
        mu = b.orbit.multipliers
        assert abs(mu[0] - 1.0) < 1e-8 and abs(mu[1]) < 1.0
    unstable = [o for o in br.points if not o.stable]
    assert len(unstable) >= 5
    assert all(lo - 1e-9 <= o.w <= hi + 1e-9 for o in unstable)
    assert all(o.multipliers[0].real > 1.0 and o.multipliers[0].imag == 0 for o in unstable)
    # a saddle between the two stable responses at w = 0.91
    at = [o for o in br.points if abs(o.w - 0.91) < 0.004]
    assert {o.stable for o in at} == {True, False}
    df = bs.to_dataframe()
    assert list(df.groupby("segment")["stable"].first()) == [True, False, True]
    assert br.w.min() <= 0.8 + 1e-12 and br.w.max() >= 1.1

    # the sweeps: located jumps (refined to 1e-3) sit on the folds
    jumps = find_jumps(hypoid.sweep(TP201, hypoid.frequency_grid(0.8, 1.1, 0.01)), refine=True, tol=1e-3)
    up = [j for j in jumps.jumps if j.branch == "up"]
    down = [j for j in jumps.jumps if j.branch == "down"]
    assert len(up) == 1 and len(down) == 1
    assert abs(up[0].w - hi) <= 1e-3 and abs(down[0].w - lo) <= 1e-3
    # and a fine sweep's hysteresis interval (up and down differ) lies between the folds
    grid = np.round(np.arange(0.870, 0.9451, 0.001), 6)
    ds = hypoid.sweep(TP201, grid).dataset
    differ = grid[np.abs(ds.fd_std.sel(direction="up") - ds.fd_std.sel(direction="down")).values > 1e-3]
    assert lo - 1e-3 <= differ.min() and differ.max() <= hi + 1e-3
    assert differ.min() - lo < 2e-3 and hi - differ.max() < 2e-3


def test_softening_and_hardening_jumps_of_tp137_sit_on_folds():
    # the paper: Tp 1.37 has a softening jump (lower frequency) and a hardening one (upper)
    case = hypoid.LoadCase.from_table(1.37, zeta=0.04)
    bs = compute_branches(case, 0.75, 1.0)
    f = bs.folds()
    assert len(f) == 4 and len(bs.branches) == 1
    stab = list(bs.to_dataframe().groupby("segment")["stable"].first())
    assert stab == [True, False, True, False, True]
    jumps = find_jumps(hypoid.sweep(case, hypoid.frequency_grid(0.75, 1.0, 0.01)), refine=True, tol=1e-3)
    got = {(j.branch, j.kind): j.w for j in jumps.jumps}
    assert len(got) == 4 == len(jumps.jumps)
    # softening loop: down sweep drops at the left fold, up sweep jumps at the right one;
    # hardening loop: down sweep jumps at its left fold, up sweep drops at its right one
    want = {("down", "softening"): f[0], ("up", "softening"): f[1],
            ("down", "hardening"): f[2], ("up", "hardening"): f[3]}
    for key, w_fold in want.items():
        assert abs(got[key] - w_fold) <= 1e-3, key


def test_branch_orbits_are_the_sweeps_steady_states(branches_201):
    br = branches_201.branches[0]
    for w, w_from in ((0.9, 0.8), (0.9, 1.1), (1.05, 1.1)):
        x, pt = sweep_point(TP201, w, w_from=w_from)
        near = [o for o in br.points if o.stable and abs(o.w - w) < 0.01]
        orbit = shoot(TP201, w, x0=min(near, key=lambda o: np.max(np.abs(o.x - x))).x)
        assert np.max(np.abs(orbit.x - x)) < 1e-7 * (1 + max(abs(x)))
        assert orbit.fd_std == pytest.approx(float(pt.fd_std), rel=1e-7)
        assert orbit.impact == ImpactType(int(pt.impact))


def test_period_doubling_and_period_two_orbits():
    bs = compute_branches(TP099, 1.85, 2.15, seed_step=0.01)
    pds = [b for b in bs.bifurcations if b.type == "period_doubling" and b.orbit.n_periods == 1]
    assert len(pds) == 2
    for b in pds:
        assert abs(b.orbit.multipliers[0] + 1.0) < 1e-8
    w1, w2 = sorted(b.w for b in pds)
    assert 1.90 < w1 < 1.93 and 2.06 < w2 < 2.09
    p1 = shoot(TP099, 1.95, n_periods=1, x0=bs.branches[0].points[0].x)
    assert not p1.stable and p1.multipliers[0].real < -1.0
    # the sweep settles on a period-2 response there; shooting P^2 finds it, stable
    x, pt = sweep_point(TP099, 1.95, w_from=1.85)
    assert int(pt.period) == 2
    p2 = shoot(TP099, 1.95, x0=x, n_periods=2)
    assert p2.stable and p2.n_periods == 2 and p2.fd_std == pytest.approx(float(pt.fd_std), rel=1e-7)
    assert np.max(np.abs(period_map(TP099, 1.95, p2.x)[0] - p2.x)) > 0.1  # not period 1
    assert any(b.n_periods == 2 for b in bs.branches)


# -- output and command line --------------------------------------------------------------------
def test_branch_set_tables_for_plotting(branches_201, tmp_path):
    bs = branches_201
    df = bs.to_dataframe()
    for col in ("branch", "segment", "w", "fd_std", "fd_mean", "p_min", "p_max", "impact", "stable",
                "mu1_re", "mu1_im", "mu2_re", "mu2_im"):
        assert col in df.columns
    assert set(df.impact) >= {"N1", "S1", "D"}
    bf = bs.bifurcation_frame()
    assert list(bf.type) == ["fold", "fold"]
    # The folds, read from the orbit table alone (not from the bifurcation list): the turning
    # points of w along the continuation curve, where the stability flips between segments.
    w = df.w.to_numpy()
    turns = np.flatnonzero(np.sign(np.diff(w[:-1])) != np.sign(np.diff(w[1:]))) + 1
    assert len(turns) == 2
    step = np.abs(np.diff(w)).max()
    for t, w_fold in zip(sorted(turns, key=lambda k: w[k]), sorted(bf.w)):
        assert abs(w[t] - w_fold) < step  # the located fold lies within one continuation step
        assert set(df.stable.iloc[t - 2:t + 3]) == {True, False}  # and stability flips there
    assert sorted(bf.w) == pytest.approx(FOLDS_2_01, abs=2e-6)  # hypoid branches, recorded
    bs.save(tmp_path / "b.nc")
    ds = xr.load_dataset(tmp_path / "b.nc")
    assert ds.sizes["orbit"] == len(df) and np.allclose(ds.w.values, df.w.values)
    assert list(ds.bifurcation_type.values) == ["fold", "fold"]


def test_cli_branches_writes_the_json_schema(tmp_path, capsys, branches_201):
    out = tmp_path / "b.json"
    assert main(["branches", "--load", "2.01", "--w-min", "0.8", "--w-max", "1.1", "--output", str(out)]) == 0
    doc = json.loads(out.read_text())
    pts = doc["branches"][0]["points"]
    assert set(pts[0]) >= {"w", "fd_std", "fd_mean", "impact", "stable", "multipliers"}
    assert all(len(m) == 2 and len(m[0]) == 2 for m in (p["multipliers"] for p in pts))
    assert {p["stable"] for p in pts} == {True, False}
    assert [b["type"] for b in doc["bifurcations"]] == ["fold", "fold"]
    assert [b["w"] for b in doc["bifurcations"]] == pytest.approx(branches_201.folds(), abs=1e-12)
    assert pts[0]["w"] == pytest.approx(0.8) and pts[0]["impact"] == "N1"
    assert "folds at 0.88514, 0.93098" in capsys.readouterr().err


@pytest.mark.parametrize("argv,msg", [
    (["--w-min", "1.1", "--w-max", "0.8", "--output", "b.json"], "w_min < w_max"),
    (["--w-min", "0.8", "--w-max", "1.1", "--output", "b.csv"], "unknown file type"),
    (["--w-min", "0.8", "--w-max", "inf", "--output", "b.json"], "must be finite"),
    (["--w-min", "0.8", "--w-max", "1.1", "--max-period", "0", "--output", "b.json"], "max-period"),
])
def test_cli_branches_bad_input_exits_2_with_one_line(argv, msg, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["branches", "--load", "2.01", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
