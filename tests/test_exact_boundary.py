"""The exact boundary (issue #16): grazing, fold and cusp curves against independent sweeps.

Every curve is checked on real runs on both sides: fine-grid up/down sweeps show hysteresis
just below a cusp and none just above it; the contact orbit keeps / loses contact on either side
of the grazing load.  The sweeps are an independent reference: they iterate the map forward from
the previous frequency's state, with no knowledge of the curves.
"""
from __future__ import annotations

import functools
import json

import numpy as np
import pytest

import hypoid
from hypoid.analysis import exact_boundary as xb
from hypoid.numerics.extrema import contact_orbit
from hypoid.numerics.period_stats import hermite_extrema
from hypoid.numerics.impact import ImpactType
from hypoid.solve.settings import resolve_settings

#: Long transients: next to a cusp a multiplier is close to 1 and the sweeps settle slowly.
LONG = resolve_settings(max_periods=5000)


@functools.lru_cache(maxsize=None)
def series():
    """Tp*(zeta) and Tp_g(zeta) at zeta 0.04 and 0.06 (the cusp continued in zeta)."""
    return {r.zeta: r for r in xb.critical_loads([0.04, 0.06], back_grazing=True, workers=2)}


def _hysteresis(tp, zeta, lo, hi, step=5e-5, case=None):
    """max |STD_up - STD_down| of a fine-grid sweep over [lo, hi] (``case``: its mesh at ``tp``)."""
    case = hypoid.LoadCase.from_table(tp, zeta=zeta) if case is None else case.copy(tp=tp, zeta=zeta)
    ds = hypoid.sweep(case, np.arange(lo, hi, step), settings=LONG).dataset
    assert int((ds.status != 0).sum()) == 0
    return float(np.max(np.abs(ds.fd_std.sel(direction="up").values - ds.fd_std.sel(direction="down").values)))


def test_parameter_path_is_the_tables_mesh():
    path = xb.ParameterPath(hypoid.LoadCase.from_table(2.01, zeta=0.04), "tp")
    assert path.mode == "table" and path.bounds == (0.99, 3.27)
    for tp in (0.99, 1.6, 2.01, 2.55, 3.27):
        assert np.array_equal(path.prm(tp), hypoid.LoadCase.from_table(tp, zeta=0.04).to_array())
    # the same path at another damping ratio (one entry changed, no new case built)
    other = path.at_zeta(0.07)
    assert other.case.zeta == 0.07 and path.case.zeta == 0.04
    for tp in (0.99, 2.3, 3.27):
        assert np.array_equal(other.prm(tp), hypoid.LoadCase.from_table(tp, zeta=0.07).to_array())
    fixed = xb.ParameterPath(hypoid.LoadCase.from_table(2.01, zeta=0.04), "tp", fixed_mesh=True)
    assert fixed.mode == "fixed"
    assert np.array_equal(fixed.at_zeta(0.07).prm(3.0), hypoid.LoadCase.from_table(2.01, zeta=0.07).copy(tp=3.0).to_array())
    assert np.array_equal(fixed.prm(3.0)[2:], hypoid.LoadCase.from_table(2.01).copy(tp=3.0).to_array()[2:])
    with pytest.raises(hypoid.ValidationError, match="parameter"):
        xb.ParameterPath(hypoid.LoadCase.from_table(2.01), "mass")


def test_hermite_extremum_inside_a_step():
    # a parabola sampled at its ends: the interpolant's minimum is the parabola's
    lo, th, hi, _ = hermite_extrema(1.0, -1.0, 1.0, 1.0)  # p = 1 - th + th^2 (scaled slopes)
    assert th == pytest.approx(0.5) and lo == pytest.approx(0.75) and hi == 1.0


def test_contact_orbit_extrema_converge_at_256_steps():
    prm = hypoid.LoadCase.from_table(2.9, zeta=0.04).to_array()
    out, ref = np.empty(7), np.empty(7)
    contact_orbit(prm, 1.0, 256, out)
    contact_orbit(prm, 1.0, 16384, ref)
    assert abs(out[0] - ref[0]) < 1e-7 and abs(out[2] - ref[2]) < 1e-7
    # read off the 256-step grid instead, the extremum is much further off
    sim = hypoid.simulate(hypoid.LoadCase.from_table(2.9, zeta=0.04), 1.0)
    assert abs(sim.p.min() - ref[0]) > 10 * abs(out[0] - ref[0])


def test_the_chains_on_two_threads_give_the_serial_results_bit_for_bit():
    """The cusp, grazing and back-side chains above and below the seed zeta run side by side on
    two threads; run one after another in this thread they give the same numbers exactly."""
    serial = xb.critical_loads([0.04, 0.06], back_grazing=True, workers=1)
    for r in serial:
        assert all(np.isfinite([r.tp_star, r.w_cusp, r.tp_grazing, r.tp_back_grazing]))
        assert r.to_dict() == series()[r.zeta].to_dict()
    # one zeta on each side of the seed (0.04) and the seed itself
    zetas = [0.03, 0.04, 0.05]
    two = xb.critical_loads(zetas, workers=2, w_min=0.9, w_max=1.1)
    one = xb.critical_loads(zetas, workers=1, w_min=0.9, w_max=1.1)
    assert [r.to_dict() for r in two] == [r.to_dict() for r in one]
    assert np.isfinite(two[2].tp_star) and two[0].tp_star != two[2].tp_star
    with pytest.raises(hypoid.ValidationError, match="workers"):
        xb.critical_loads([0.04], workers=0)


def test_cusp_ends_the_hysteresis_at_zeta_004():
    r = series()[0.04]
    assert 2.70 < r.tp_star < 2.73 and r.w_cusp == pytest.approx(0.9824, abs=1e-3)
    w = r.w_cusp
    # just below the cusp: two stable orbits over a narrow window (up and down differ) ...
    assert _hysteresis(r.tp_star - 0.015, 0.04, w - 0.004, w + 0.001) > 0.05
    # ... just above: one response, up and down agree on a 5e-5 grid
    assert _hysteresis(r.tp_star + 0.004, 0.04, w - 0.002, w + 0.003) < 1e-4


def test_the_bisection_bracket_of_tp_star_lies_above_the_cusp():
    """Issue #16 gave Tp*(0.04) in [2.7225, 2.7263], from bisection over sweeps.  The cusp is at
    2.7165: between the two the hysteresis is gone, and the bisection's jump detector flags the
    steep flank of the single-valued response instead.  Real sweeps, up against down, on a 5e-5
    grid with long transients: a hysteresis loop at Tp 2.70, none at 2.72."""
    from hypoid.analysis.boundary_map import boundary_cell

    r = series()[0.04]
    assert r.tp_star == pytest.approx(2.7165, abs=1e-4) and r.w_cusp == pytest.approx(0.9824, abs=1e-4)
    assert r.tp_grazing == pytest.approx(2.8961, abs=1e-4)
    assert _hysteresis(2.70, 0.04, 0.977, 0.985) > 0.1
    assert _hysteresis(2.72, 0.04, 0.977, 0.987) < 1e-4
    # the bisection's own test (boundary_cell on the default grid) still calls 2.72 a jump: the
    # bracket measures the detector's resolution on the steep flank, not the end of hysteresis
    cell = boundary_cell(hypoid.LoadCase.from_table(2.72, zeta=0.04), hypoid.frequency_grid(), resolve_settings())
    assert cell["n_jumps"] > 0 and cell["n_hysteresis"] == 0


def test_cusp_continued_in_zeta_matches_sweeps():
    r = series()[0.06]
    assert 2.2 < r.tp_star < 2.3
    w = r.w_cusp
    assert _hysteresis(r.tp_star - 0.015, 0.06, w - 0.005, w + 0.001) > 0.05
    assert _hysteresis(r.tp_star + 0.005, 0.06, w - 0.003, w + 0.003) < 1e-4


@pytest.mark.parametrize("zeta", [0.04, 0.06])
def test_back_side_grazing_load_separates_double_sided_impacts_from_single_sided(zeta):
    """Below the top Tp_b of the back-side grazing curve the sweeps near its frequency reach the
    back flank (p_min < -1, double-sided impacts D); above it no sweep point does, anywhere.
    The orbit there is the resonant (upper) one: the down sweep reaches it from above the
    hysteresis loop, so the fine grid starts 0.05 above the top's frequency."""
    r = series()[zeta]
    assert 0.99 < r.tp_back_grazing < r.tp_grazing and abs(r.w_back_grazing - r.w_cusp) < 0.06
    w = r.w_back_grazing
    window = np.arange(w - 0.006, w + 0.05, 5e-4)
    below = hypoid.sweep(hypoid.LoadCase.from_table(r.tp_back_grazing - 0.01, zeta=zeta), window).dataset
    down = below.sel(direction="down")
    assert float(down.p_min.min()) < -1.0 and int(ImpactType.D) in set(down.impact.values)
    for grid in (window, None):
        case = hypoid.LoadCase.from_table(r.tp_back_grazing + 0.01, zeta=zeta)
        above = (hypoid.sweep(case) if grid is None else hypoid.sweep(case, grid)).dataset
        assert float(above.p_min.min()) > -1.0 and int(ImpactType.D) not in set(above.impact.values.ravel())


@pytest.mark.parametrize("zeta", [0.04, 0.06])
def test_grazing_load_separates_contact_kept_from_lost(zeta):
    r = series()[zeta]
    assert r.tp_star < r.tp_grazing < 3.27
    above = hypoid.sweep(hypoid.LoadCase.from_table(r.tp_grazing + 0.01, zeta=zeta)).dataset
    assert set(np.unique(above.impact.values)) == {int(ImpactType.N1)}
    assert float(above.p_min.min()) > 1.0
    below = hypoid.simulate(hypoid.LoadCase.from_table(r.tp_grazing - 0.01, zeta=zeta), r.w_grazing)
    assert below.stats["impact"] == int(ImpactType.S1)


def test_fold_curve_through_both_folds_of_tp_201():
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    bc = xb.boundary_curves(case, 0.86, 1.0, value_range=(2.0, 2.75), grazing=False, period_doubling=False,
                            max_points=150)
    folds = bc.folds
    assert len(folds) == 1  # the two folds of the loop are one curve through the cusp
    f = folds[0]
    # where the curve crosses Tp = 2.01 (linear interpolation between neighbouring points): the
    # folds that compute_branches locates on the Tp 2.01 branch
    d = f.value - 2.01
    cross = [f.w[i] if d[i] == 0 else f.w[i] - d[i] * (f.w[i + 1] - f.w[i]) / (d[i + 1] - d[i])
             for i in range(len(d) - 1) if d[i] == 0 or d[i] * d[i + 1] < 0]
    assert len(cross) == 2
    assert min(cross) == pytest.approx(0.8851, abs=2e-4) and max(cross) == pytest.approx(0.9310, abs=5e-4)
    assert bc.critical == pytest.approx(series()[0.04].tp_star, abs=1e-6)
    assert set(f.label) == {"jump"}
    assert "tp* = 2.716" in bc.summary().lower()
    # the back-side grazing curve through the branch's stable touch of p = -1 (w ~0.971): its
    # top is the critical_loads' Tp_b (the cusp-like continuation in zeta, another route)
    b = max(bc.back_grazing, key=lambda c: c.value.max())
    assert bc.back_grazing_value == pytest.approx(series()[0.04].tp_back_grazing, abs=1e-6)
    assert b.value.max() <= bc.back_grazing_value + 1e-9 and "stable" in set(b.label)
    # where the curve crosses Tp 2.01: its points there, corrected onto the curve at Tp = 2.01
    system = xb.OrbitCurveSystem(xb.ParameterPath(case, "tp"), "back_grazing", 256)
    d = b.value - 2.01
    cross = []
    for i in (i for i in range(len(d) - 1) if d[i] * d[i + 1] < 0):
        f = d[i] / (d[i] - d[i + 1])
        u = np.array([b.p0[i], b.v0[i], b.w[i], b.value[i]]) * (1 - f) + np.array(
            [b.p0[i + 1], b.v0[i + 1], b.w[i + 1], b.value[i + 1]]) * f
        u[3] = 2.01
        z = xb.Arclength(system, np.ones(4)).correct(u, None, (np.eye(4)[3], u))[0]
        cross.append(float(z[2]))
    cross = [c for c in sorted(cross) if c > 0.96]
    assert len(cross) == 1 and cross[0] < 0.98
    # independent: a fine sweep at Tp 2.01 loses the back-side contact where the curve says
    # (p_min interpolated between the two grid points around its crossing of -1)
    ds = hypoid.sweep(case, np.arange(cross[0] - 0.004, cross[0] + 0.004, 2.5e-4)).dataset
    for direction in ("up", "down"):
        pm = ds.p_min.sel(direction=direction).values
        imp = ds.impact.sel(direction=direction).values
        w = ds.frequency.values
        assert np.all(imp[pm < -1.0] == int(ImpactType.D)) and np.all(imp[pm > -1.0] == int(ImpactType.S1))
        (k,) = np.where(np.diff(np.sign(pm + 1.0)) != 0)[0]
        w_sweep = w[k] + (pm[k] + 1.0) / (pm[k] - pm[k + 1]) * (w[k + 1] - w[k])
        assert w_sweep == pytest.approx(cross[0], abs=2e-5)
    data = bc.to_dataset()
    assert "back_grazing" in set(data["kind"].values) and data.attrs["back_grazing_value"] == bc.back_grazing_value


def test_boundary_curves_save_and_load(tmp_path):
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    bc = xb.boundary_curves(case, 0.86, 1.0, value_range=(2.0, 2.2), grazing=False, period_doubling=False,
                            max_points=30)
    kinds = [c.kind for c in bc.curves]
    assert kinds[0] == "fold" and "back_grazing" in kinds
    for suffix in (".json", ".nc"):
        bc.save(tmp_path / f"b{suffix}")
        back = xb.BoundaryCurves.load(tmp_path / f"b{suffix}")
        assert [c.kind for c in back.curves] == [c.kind for c in bc.curves]
        for c, c0 in zip(back.curves, bc.curves):
            assert np.allclose(c.w, c0.w) and np.allclose(c.p0, c0.p0) and list(c.label) == list(c0.label)
        assert back.back_grazing_value == bc.back_grazing_value or not np.isfinite(bc.back_grazing_value)
    with pytest.raises(hypoid.ValidationError, match="path"):
        bc.save(tmp_path / "b.csv")


def test_boundary_curves_stop_at_the_first_poll_that_says_cancelled():
    """``cancelled`` is asked at each continuation step: a run that is never cancelled polls N
    times and returns its curves; one cancelled at poll N // 2 (inside the fold curve's
    pseudo-arclength) polls no more and returns None."""
    import sys

    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    opts = dict(value_range=(2.0, 2.2), grazing=False, period_doubling=False, max_points=30)
    polls, where = [], []

    def never():
        polls.append(1)
        where.append(type(sys._getframe(2).f_locals.get("self")).__name__)  # check() <- the stepper
        return False

    full = xb.boundary_curves(case, 0.86, 1.0, cancelled=never, **opts)
    assert full is not None and full.curves[0].kind == "fold"
    n = len(polls)
    assert n > 20 and {"Continuation", "Arclength"} <= set(where)  # the branches' steps, then the curves'
    stop_at = next(i for i in range(n // 2, n) if where[i] == "Arclength") + 1
    polls.clear()

    def at_stop():
        polls.append(1)
        return len(polls) >= stop_at

    assert xb.boundary_curves(case, 0.86, 1.0, cancelled=at_stop, **opts) is None
    assert len(polls) == stop_at  # nothing asked (so nothing computed) after the cancel


def test_cli_boundary_json(tmp_path, capsys):
    from hypoid.cli import main

    out = tmp_path / "c.json"
    assert main(["boundary", "--zeta", "0.04", "--units", "physical", "--output", str(out)]) == 0
    doc = json.loads(out.read_text())
    row = doc["critical_loads"][0]
    assert row["tp_star"] == pytest.approx(series()[0.04].tp_star, abs=1e-8)
    assert {"zeta", "tp_star", "w_cusp", "tp_grazing", "tp_star_nm", "w_cusp_hz", "w_cusp_rpm"} <= set(row)
    assert row["tp_back_grazing"] == pytest.approx(series()[0.04].tp_back_grazing, abs=1e-8)
    assert {"w_back_grazing", "tp_back_grazing_nm", "w_back_grazing_hz"} <= set(row)
    assert [c["kind"] for c in doc["curves"]] == ["cusp", "grazing_envelope", "back_grazing_envelope"]


@pytest.mark.parametrize("argv, field", [
    (["boundary", "--zeta", "2", "--output", "x.json"], "zeta"),
    (["boundary", "--zeta", "0.04", "--output", "x.csv"], "--output"),
    (["boundary", "--parameter", "zeta", "--output", "x.json"], "--load"),
    (["boundary", "--zeta", "0.04", "--w-min", "2", "--w-max", "1", "--output", "x.json"], "--w-min"),
])
def test_cli_boundary_bad_input_one_line(argv, field, capsys, tmp_path, monkeypatch):
    from hypoid.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and field in err and "Traceback" not in err


def test_fixed_mesh_reading_of_the_load():
    base = hypoid.LoadCase.from_table(2.01, zeta=0.06)
    r = xb.critical_load(0.06, case=base, fixed_mesh=True)
    assert r.mode == "fixed" and 2.4 < r.tp_star < 2.8
    # the table's reading ends the jumps at a different load: the mesh's load dependence matters
    assert abs(r.tp_star - series()[0.06].tp_star) > 0.1
    w = r.w_cusp
    assert _hysteresis(r.tp_star - 0.015, 0.06, w - 0.005, w + 0.001, case=base) > 0.05
    assert _hysteresis(r.tp_star + 0.005, 0.06, w - 0.003, w + 0.003, case=base) < 1e-4


def test_critical_damping_is_the_inverse_of_the_critical_load():
    r = xb.critical_damping(2.01)
    assert 0.06 < r.value_star < 0.08
    ship = xb.shipped_series()
    # Tp*(zeta*(2.01)) = 2.01, through the shipped Table 2 series
    assert xb.interp_series(ship, r.value_star, "tp_star") == pytest.approx(2.01, abs=2e-3)
    assert r.value_grazing > r.value_star


def test_sweeps_see_a_grazing_excursion_inside_one_step():
    from scipy.optimize import brentq

    path = xb.ParameterPath(hypoid.LoadCase.from_table(2.01, zeta=0.04), "tp")
    out = np.empty(7)

    def pmin(tp, w):
        contact_orbit(path.prm(tp), w, 256, out)
        return out[0]

    # the contact orbit dips 1e-6 into the gap between two grid points, at w = 1.0005
    w = 1.0005
    tp = brentq(lambda x: pmin(x, w) - (1 - 1e-6), 2.8, 3.0, xtol=1e-13)
    sim = hypoid.simulate(hypoid.LoadCase.from_table(tp, zeta=0.04), w)
    assert sim.p.min() > 1.0 + 1e-5  # every grid point in contact ...
    assert sim.stats["p_min"] == pytest.approx(1 - 1e-6, abs=1e-7)  # ... the step's interior not
    assert sim.impact == ImpactType.S1


def test_sweep_p_min_is_the_in_step_extremum():
    case = hypoid.LoadCase.from_table(2.9, zeta=0.04)
    ref = np.empty(7)
    contact_orbit(case.to_array(), 1.0, 16384, ref)
    sim = hypoid.simulate(case, 1.0)
    assert abs(sim.stats["p_min"] - ref[0]) < 1e-7 and abs(sim.stats["p_max"] - ref[2]) < 1e-7
    assert abs(sim.p.min() - ref[0]) > 1e-5  # the grid alone is off by far more


def test_exact_margins_text():
    m = xb.exact_margins(hypoid.LoadCase.from_table(2.01, zeta=0.04))
    assert m["tp_star"] == pytest.approx(series()[0.04].tp_star, abs=1e-4)
    assert m["tp_grazing"] == pytest.approx(series()[0.04].tp_grazing, abs=1e-4)
    assert "linear at every frequency above Tp_g = 2.896" in m["text"]
    assert "jumps end at Tp* = 2.716" in m["text"] and "26.0 % below it" in m["text"]
    assert m["tp_back_grazing"] == pytest.approx(series()[0.04].tp_back_grazing, abs=1e-4)
    assert m["w_back_grazing"] == pytest.approx(series()[0.04].w_back_grazing, abs=1e-4)
    assert "no back-side contact (rattle on both flanks) above Tp_b = 2.5208" in m["text"]
    assert "this load is below it: the teeth rattle on both flanks" in m["text"]
    above = xb.exact_margins(hypoid.LoadCase.from_table(2.6, zeta=0.04))["text"]
    assert "this load is above it: impacts on the drive flank only" in above
    assert xb.exact_margins(hypoid.LoadCase.from_table(2.01).copy(coast_ratio=0.5)) is None


def test_shipped_back_side_grazing_load_past_zeta_006_separates_double_sided_impacts():
    """The shipped series' Tp_b at zeta 0.081 (past 0.064, where the continuation of the top in
    zeta hands over to a fresh top from a sweep at each zeta; interpolated between the series'
    points): sweeps 0.01 below it reach the back flank (impact type D), 0.01 above it no sweep
    point does, on the fine window or the whole default grid."""
    ship = xb.shipped_series()
    zeta = 0.081
    tb, w = xb.interp_series(ship, zeta, "tp_back_grazing"), xb.interp_series(ship, zeta, "w_back_grazing")
    assert 1.6 < tb < xb.interp_series(ship, zeta, "tp_star") and 0.9 < w < 0.95
    # the series is finite from zeta 0.026 to 0.144 and says why beyond (below the table's range)
    ok = np.isfinite(ship["tp_back_grazing"])
    assert ship["zeta"][ok].min() == pytest.approx(0.026) and ship["zeta"][ok].max() == pytest.approx(0.144)
    assert np.all(np.diff(ship["tp_back_grazing"][ok]) < 0)
    window = np.arange(w - 0.006, w + 0.05, 5e-4)
    below = hypoid.sweep(hypoid.LoadCase.from_table(tb - 0.01, zeta=zeta), window).dataset
    down = below.sel(direction="down")
    assert float(down.p_min.min()) < -1.0 and int(ImpactType.D) in set(down.impact.values)
    for grid in (window, None):
        case = hypoid.LoadCase.from_table(tb + 0.01, zeta=zeta)
        above = (hypoid.sweep(case) if grid is None else hypoid.sweep(case, grid)).dataset
        assert float(above.p_min.min()) > -1.0 and int(ImpactType.D) not in set(above.impact.values.ravel())


def test_grazing_curve_and_its_envelope():
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    path = xb.ParameterPath(case, "tp")
    curves, _ = xb.grazing_curve(path, 0.95, 1.05)
    assert len(curves) == 1
    g = curves[0]
    # the envelope is the curve's highest load, at the same frequency
    i = int(np.argmax(g.value))
    assert g.value[i] == pytest.approx(series()[0.04].tp_grazing, abs=2e-4)
    assert g.w[i] == pytest.approx(series()[0.04].w_grazing, abs=5e-3)
    # on the curve the contact orbit touches p = 1; either side of it, at a frequency away from
    # the resonance peak, the sweep point keeps / loses contact
    out = np.empty(7)
    for w, tp in zip(g.w[::7], g.value[::7]):
        contact_orbit(path.prm(tp), w, 256, out)
        assert out[0] == pytest.approx(1.0, abs=1e-8)
    k = int(np.argmin(np.abs(g.w - 1.04)))
    w, tp = g.w[k], g.value[k]
    assert hypoid.simulate(hypoid.LoadCase.from_table(tp + 0.02, zeta=0.04), w).impact == ImpactType.N1
    assert hypoid.simulate(hypoid.LoadCase.from_table(tp - 0.02, zeta=0.04), w).impact != ImpactType.N1


def test_dashboard_verdict_gives_the_exact_margins():
    from hypoid.components.verdict import verdict

    from conftest import paper_sweep

    v = verdict(paper_sweep(2.01))
    assert v["exact"]["tp_star"] == pytest.approx(2.7165, abs=1e-4)
    assert "this load is 26.0 % below it" in v["exact"]["text"]
    assert "no back-side contact (rattle on both flanks) above Tp_b = 2.5208" in v["exact"]["text"]
    # a sweep over another range: the shipped series does not apply
    assert verdict(hypoid.sweep(hypoid.LoadCase.from_table(2.01), [0.9, 1.0]))["exact"] is None


def test_case_report_boundary_section_gives_tp_b():
    """The case report's exact-boundary section: the margin sentence and the table with Tp_b, the
    shipped series' value at zeta 0.04 (the same as the continuation's)."""
    from hypoid.reporting.case_report import case_report

    from conftest import paper_sweep

    html = case_report(hypoid.LoadCase.from_table(2.01, zeta=0.04), result=paper_sweep(2.01), refine=False)
    section = html[html.index('id="exact-boundary"'):]
    assert "<th>Tp_b</th>" in section and f"<td>{series()[0.04].tp_back_grazing:.4f}</td>" in section
    assert "Linear at every frequency above Tp_g = 2.8961" in section
    assert "no back-side contact (rattle on both flanks) above Tp_b = 2.5208" in section


def test_light_damping_jumps_beyond_the_table_and_says_so():
    r = xb.critical_load(zeta=0.02)
    assert not np.isfinite(r.tp_star) and "left_table_range" in r.reason
    assert not np.isfinite(r.tp_grazing) and "above_range" in r.reason
    # independent: the sweep at the table's largest load still jumps, and still impacts
    res = hypoid.sweep(hypoid.LoadCase.from_table(3.27, zeta=0.02))
    assert hypoid.find_jumps(res).n_jumps > 0


def test_period_doubling_curve_of_tp_099_is_where_continuation_at_another_load_doubles():
    """The period-doubling curve of Tp 0.99 (w 1.6..2.1), continued in the load, against an
    independent run: the branches computed afresh at a load on the curve have a period doubling at
    the curve's frequency."""
    bc = hypoid.boundary_curves(hypoid.LoadCase.from_table(0.99), 1.6, 2.1, grazing=False, max_points=60)
    (pd,) = [c for c in bc.curves if c.kind == "period_doubling"]
    assert "left_table_range" in pd.stop_reason
    i = int(np.argmin(np.abs(pd.value - 1.1)))  # a point of the curve well inside the table
    tp, w = float(pd.value[i]), float(pd.w[i])
    assert abs(tp - 1.1) < 0.02
    found = hypoid.compute_branches(hypoid.LoadCase.from_table(tp), w - 0.03, w + 0.03, max_period=2)
    doublings = [b.w for b in found.bifurcations if b.type == "period_doubling"]
    assert doublings and min(abs(d - w) for d in doublings) < 2e-3, (w, doublings)


#: Dormand-Prince with a tight steady-state test (the default 1e-9 leaves the orbit ~1e-8 short of periodic).
DOPRI5 = resolve_settings(method="dopri5", steady_tol=1e-12)


@pytest.mark.parametrize("tp, w", [(2.9, 1.0), (2.01, 0.95)])
def test_dopri5_p_min_max_are_the_in_step_extrema(tp, w):
    """Dormand-Prince sweeps read p_min / p_max off the continuous extension's in-step extrema:
    against the DOP853 reference's extrema (located as events p' = 0), on an always-in-contact
    orbit (N1, p_min near 1) and a double-sided impacting one (D)."""
    from reference import period_extrema, steady_reference

    case = hypoid.LoadCase.from_table(tp, zeta=0.04)
    sim = hypoid.simulate(case, w, settings=DOPRI5)
    _, _, x, _ = steady_reference(case, w, [sim.p[0], sim.dp[0]], tol=1e-12)
    lo, hi, _ = period_extrema(case, w, x)
    assert abs(sim.stats["p_min"] - lo) < 2e-8 and abs(sim.stats["p_max"] - hi) < 2e-8
    # the recorded samples alone are much further off
    assert max(abs(sim.p.min() - lo), abs(sim.p.max() - hi)) > 1e-6


def test_dopri5_sees_a_grazing_excursion_between_its_sample_points():
    """An orbit that leaves drive contact for a moment (p dips 2e-6 below 1, for ~1e-3 of a
    period: far less than a quarter of a Dormand-Prince step) is located as a contact switch:
    single-sided impact S1 with the dip's depth as p_min, as the DOP853 reference says."""
    from scipy.optimize import brentq

    from reference import period_extrema, steady_reference

    out = np.empty(7)
    w = 1.0005

    def pmin(tp):  # the converged contact orbit (16384 steps: ~1e-10 from exact)
        contact_orbit(hypoid.LoadCase.from_table(tp, zeta=0.04).to_array(), w, 16384, out)
        return out[0]

    tp = brentq(lambda x: pmin(x) - (1 - 2e-6), 2.8, 3.0, xtol=1e-13)
    case = hypoid.LoadCase.from_table(tp, zeta=0.04)
    sim = hypoid.simulate(case, w, settings=DOPRI5)
    _, _, x, _ = steady_reference(case, w, [sim.p[0], sim.dp[0]], tol=1e-12)
    lo, _, visited = period_extrema(case, w, x)
    assert lo == pytest.approx(1 - 2e-6, abs=2e-8) and 0 in visited  # the reference leaves contact
    assert sim.p.min() > 1.0  # every recorded sample is in contact ...
    assert sim.stats["p_min"] == pytest.approx(lo, abs=2e-8)  # ... the step's interior is not
    assert sim.impact == ImpactType.S1 and sim.stats["switches_per_period"] == pytest.approx(2.0)
