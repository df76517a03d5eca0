"""Integrators: tableau invariants, order of accuracy on an exact solution, agreement with an
independent high-accuracy reference, and the exactness of the always-in-contact shortcut."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import hypoid
from helpers import paper_sweep
from hypoid.numerics.dopri5 import DP_CTRL, dp5_period
from hypoid.numerics.period_stats import NPS, PS_MASK
from hypoid.numerics.period_table import tabulate
from hypoid.numerics.rk4 import NO_JACOBIAN, rk4_period
from hypoid.numerics.tableau import DOPRI5, DP_A, DP_B, DP_C, DP_E, DP_P, RK4, RK4_A, RK4_B, RK4_C
from hypoid.model.mesh import HarmonicSeries, MeshParameters
from reference import steady_reference


@pytest.mark.parametrize("tab", [RK4, DOPRI5], ids=lambda t: t.name)
def test_tableau_invariants(tab):
    assert np.isclose(tab.B.sum(), 1.0, rtol=0, atol=1e-15)
    assert np.allclose(tab.A.sum(axis=1), tab.C, rtol=0, atol=1e-15)
    assert np.allclose(np.triu(tab.A), 0.0)  # explicit
    assert np.isclose(tab.E.sum(), 0.0, atol=1e-15)  # error weights: B - B_hat, both sum to 1


def test_dopri5_dense_output_ends_at_the_step_solution():
    assert np.allclose(DOPRI5.P.sum(axis=1), DOPRI5.B, atol=1e-14)
    assert np.allclose(DOPRI5.A[-1], DOPRI5.B)  # FSAL: the last stage is the new point


def linear_case(w=1.3, tp=3.0, ea=0.2, zeta=0.05):
    """Constant coefficients (L = k = 1), harmonic forcing through e: always in contact."""
    mesh = MeshParameters(eta=0.74, lambda_p=HarmonicSeries("lambda_p", [0.0]),
                          lambda_g=HarmonicSeries("lambda_g", [0.0]), k=HarmonicSeries("k", [0.0]),
                          e=HarmonicSeries("e", [ea], [0.3]))
    return hypoid.LoadCase(tp=tp, zeta=zeta, mesh=mesh)


def exact_state(case, w, x0, t):
    """p'' + 2 zeta p' + p - 1 = Fs + w^2 ea cos(w t + phi): particular + matrix exponential."""
    z, fs = case.zeta, case.fs
    ea, ph = case.mesh.e.amplitudes[0], case.mesh.e.phases[0]
    H = w**2 * ea / (1 - w**2 + 2j * z * w)
    yp = lambda tt: np.array([(H * np.exp(1j * (w * tt + ph))).real,  # noqa: E731
                              (1j * w * H * np.exp(1j * (w * tt + ph))).real])
    A = np.array([[0.0, 1.0], [-1.0, -2 * z]])
    y0 = np.array([x0[0] - 1 - fs, x0[1]]) - yp(0.0)
    y = expm(A * t) @ y0 + yp(t)
    return np.array([y[0] + 1 + fs, y[1]])


def run_rk4(case, w, x0, n_steps, periods):
    prm = case.to_array()
    h = 2 * np.pi / w / n_steps
    table = tabulate(w, prm, n_steps)
    maps = np.zeros((3, n_steps, 6))
    built = np.zeros(3, dtype=np.int64)
    ps = np.zeros(NPS)
    x = np.array(x0, float)
    for _ in range(periods):
        rk4_period(x, prm, w, h, table, maps, built, case.fs, RK4_A, RK4_B,
                   RK4_C, ps, np.zeros((0, 3)), 0, NO_JACOBIAN)
    assert int(ps[PS_MASK]) == 1  # stayed in drive contact: the exact solution applies
    return x


def run_dopri5_fixed(case, w, x0, n_steps, periods):
    """Dormand-Prince with the controller disarmed (huge tolerances): h = T / n_steps."""
    prm = case.to_array()
    period = 2 * np.pi / w
    hs = np.array([period / n_steps, 1e-4])
    ps = np.zeros(NPS)
    x = np.array(x0, float)
    for _ in range(periods):
        dp5_period(x, prm, w, case.fs, hs, 1e6, 1e6, period / n_steps, DP_A, DP_B,
                   DP_C, DP_E, DP_P, DP_CTRL, ps, np.zeros((0, 3)), 0, 0)
    return x


@pytest.mark.parametrize("stepper, order, steps", [(run_rk4, 4, (16, 32, 64, 128)),
                                                   (run_dopri5_fixed, 5, (8, 16, 32, 64))],
                         ids=["rk4", "dopri5"])
def test_order_of_accuracy_on_the_exact_linear_solution(stepper, order, steps):
    case, w, periods = linear_case(), 1.3, 3
    x0 = np.array([1 + case.fs, 0.0])
    exact = exact_state(case, w, x0, periods * 2 * np.pi / w)
    errs = [np.max(np.abs(stepper(case, w, x0, n, periods) - exact)) for n in steps]
    slopes = -np.diff(np.log(errs)) / np.log(2)
    assert np.all(np.abs(slopes - order) < 0.35), (errs, slopes)


def test_dopri5_error_follows_the_tolerance():
    case, w = linear_case(), 1.3
    x0 = np.array([1 + case.fs, 0.0])
    prm, T = case.to_array(), 2 * np.pi / 1.3
    exact = exact_state(case, w, x0, 3 * T)
    errs = []
    for rtol in (1e-6, 1e-8, 1e-10):
        x, hs, ps = x0.copy(), np.zeros(2), np.zeros(NPS)
        for _ in range(3):
            dp5_period(x, prm, w, case.fs, hs, rtol, rtol * 1e-2, T / 4, DP_A, DP_B,
                       DP_C, DP_E, DP_P, DP_CTRL, ps, np.zeros((0, 3)), 0, 0)
        errs.append(np.max(np.abs(x - exact)))
    assert errs[0] > errs[1] > errs[2]
    assert all(e < 100 * r * 10 for e, r in zip(errs, (1e-6, 1e-8, 1e-10)))


REFERENCE_POINTS = [  # (Tp, w): single stable responses of every impact kind that occurs
    (2.01, 0.50), (2.01, 0.95), (2.01, 1.00), (2.01, 1.50), (0.99, 0.50), (0.99, 1.50), (2.81, 1.00),
    (3.27, 1.00),
]


def swept_up_to(tp: float, w: float, method: str):
    """The up sweep's steady state at ``w`` (continued from w = 0.1 on the paper's grid).  The
    rk4 sweeps and Tp 2.01's dopri5 sweep are the shared full ones (``paper_sweep``); another
    load's adaptive dopri5 sweep runs up to ``w`` only: the up branch to there is the same
    continuation, the frequencies above ``w`` would be work no test reads."""
    if method == "rk4" or tp == 2.01:
        return paper_sweep(tp, method=method).point("up", w)
    grid = hypoid.frequency_grid(0.1, w, 0.01)
    assert np.array_equal(grid, hypoid.frequency_grid()[:grid.size])  # a prefix of the paper's grid
    return hypoid.sweep(hypoid.LoadCase.from_table(tp), grid, direction="up", method=method).point("up", w)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
@pytest.mark.parametrize("tp, w", REFERENCE_POINTS)
def test_steady_fd_std_and_mean_agree_with_dop853_reference(tp, w, method):
    """Spec: 1e-4 relative at the defaults. Measured: ~1e-8; asserted with a 10x margin to spec."""
    pt = swept_up_to(tp, w, method)
    case = hypoid.LoadCase.from_table(tp)
    mean, std, _, _ = steady_reference(case, w, (pt["end_p"], pt["end_v"]))
    assert abs(pt["fd_std"] - std) / std < 1e-5
    assert abs(pt["fd_mean"] - mean) / mean < 1e-5


def test_reference_points_cover_every_impact_kind_seen():
    kinds = {paper_sweep(tp).point("up", w)["impact_type"].name for tp, w in REFERENCE_POINTS}
    assert kinds == {"N1", "S1", "D"}


def test_rk4_and_dopri5_sweeps_agree_everywhere_at_tp_2_01():
    a, b = paper_sweep(2.01).dataset, paper_sweep(2.01, method="dopri5").dataset
    assert (a["impact"] == b["impact"]).all()
    assert float((abs(a["fd_std"] - b["fd_std"]) / a["fd_std"]).max()) < 1e-6
    assert float((abs(a["fd_mean"] - b["fd_mean"]) / a["fd_mean"]).max()) < 1e-6


def test_contact_shortcut_is_exactly_what_iterating_gives():
    case = hypoid.LoadCase.from_table(2.01)
    fast = hypoid.sweep(case).dataset
    slow = hypoid.sweep(case, contact_shortcut=False).dataset
    assert (fast["impact"] == slow["impact"]).all()
    assert float(abs(fast["fd_std"] - slow["fd_std"]).max()) < 1e-7
    assert float(fast["transient_periods"].mean()) < float(slow["transient_periods"].mean())


def test_the_excursion_bound_stops_only_where_the_shortcut_test_has_failed():
    """transient_excursion stops iterating once ``row0 * max`` reaches the margin; the shortcut's
    verdict (margin > row0 * max) is then what the whole iteration (no margin) gives, for stable,
    slowly decaying and unstable period maps alike."""
    from hypoid.numerics.contact_shortcut import transient_excursion

    rng = np.random.default_rng(11)
    verdicts = set()
    for _ in range(3000):
        rho = rng.choice([rng.uniform(0.1, 0.9), rng.uniform(0.99, 0.99999), rng.uniform(1.0001, 1.05)])
        angle = rng.uniform(0, np.pi)
        q, _ = np.linalg.qr(rng.normal(size=(2, 2)))
        phi = rho * q @ np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]) @ q.T
        e0, e1 = rng.normal(0, 1e-3, 2)
        row0, margin = rng.uniform(1.0, 3.0), 10 ** rng.uniform(-4, -1)
        full = transient_excursion(phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1], e0, e1, row0, np.inf)
        capped = transient_excursion(phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1], e0, e1, row0, margin)
        assert (margin > row0 * capped) == (margin > row0 * full)
        verdicts.add((rho > 1.0, bool(margin > row0 * full)))
    assert {(False, True), (False, False), (True, False)} <= verdicts


@pytest.mark.parametrize("tp", [2.01, 0.99])
def test_contact_orbits_shared_by_both_directions_change_nothing(tp):
    """A sweep up and down computes each frequency's in-contact orbit once for both branches
    (numerics.branch_sweep.contact_orbits); the branches swept one direction at a time compute
    their own: every variable is the same, bit for bit, in parallel, in sequence and in chunks."""
    case = hypoid.LoadCase.from_table(tp)
    alone = {d: hypoid.sweep(case, direction=d).dataset for d in ("up", "down")}
    calls = []
    for kwargs in ({}, {"parallel": False}, {"progress": calls.append}):
        both = hypoid.sweep(case, **kwargs).dataset
        for d, ds in alone.items():
            for name in ds.data_vars:
                a, b = both[name].sel(direction=d).values, ds[name].sel(direction=d).values
                assert np.array_equal(a, b, equal_nan=True), (kwargs, d, name)
    assert sum(calls) == 2 * alone["up"].sizes["frequency"]


def test_contact_orbits_are_shared_out_without_gaps_or_overlaps():
    from hypoid.numerics.branch_sweep import contact_orbits
    from hypoid.numerics.contact_shortcut import CO_STATE, CO_USABLE, NCO

    prm, sa = hypoid.LoadCase.from_table(2.01).to_array(), hypoid.SolverSettings().to_array()
    w = hypoid.frequency_grid()
    whole = np.full((w.size, NCO), np.nan)
    contact_orbits(prm, w, sa, whole, 0, 1)
    shared = np.full((w.size, NCO), np.nan)
    owner = np.full(w.size, -1)
    for part in range(3):
        own = np.full((w.size, NCO), np.nan)
        contact_orbits(prm, w, sa, own, part, 3)
        mine = ~np.isnan(own[:, CO_STATE])
        assert (owner[mine] == -1).all()  # no row written by two parts
        owner[mine] = part
        shared[mine] = own[mine]
    assert (owner >= 0).all() and len(set(owner)) == 3
    assert np.array_equal(shared, whole, equal_nan=True)
    assert (whole[:, CO_STATE] == CO_USABLE).sum() > 200  # the in-contact frequencies of Tp 2.01


def test_steady_state_is_detected_and_reported():
    ds = paper_sweep(2.01).dataset
    assert (ds["converged"] == 1).all() and (ds["period"] == 1).all()
    assert int(ds["transient_periods"].max()) > 20  # impacting points need real transients
    assert float(ds["residual"].max()) <= hypoid.SolverSettings().steady_tol
    # a tight period budget leaves impacting points honestly flagged as not converged
    r = hypoid.sweep(hypoid.LoadCase.from_table(2.01), [0.95, 1.0], direction="up", max_periods=5,
                     min_periods=4).dataset
    assert (r["status"] == 1).all() and (r["period"] == 0).all()


def test_period_two_response_near_twice_the_natural_frequency_at_light_load():
    """Tp 0.99 sweeping up near w = 2: a subharmonic (period-2) response, seen by both methods."""
    case = hypoid.LoadCase.from_table(0.99)
    w = hypoid.frequency_grid(1.90, 2.00, 0.01)
    a = hypoid.sweep(case, w, direction="up").dataset
    b = hypoid.sweep(case, w, direction="up", method="dopri5").dataset
    both = (a["status"] == 0) & (b["status"] == 0)
    assert int(both.sum()) >= 8  # (next to the period doubling, convergence is slow: flagged)
    assert (a["period"].where(both) == b["period"].where(both)).sum() == both.sum()
    assert int(a["period"].sel(frequency=1.95).item()) == 2 == int(b["period"].sel(frequency=1.95).item())
    pt = hypoid.SweepResult(a).point("up", 1.95)
    sim = hypoid.simulate(case, 1.95, x0=(pt["end_p"], pt["end_v"]), periods=4)
    n = sim.p.size // 4
    strobe = sim.p[::n]
    assert abs(strobe[0] - strobe[2]) < 1e-6 < abs(strobe[0] - strobe[1])


def test_parallel_branches_equal_serial():
    case = hypoid.LoadCase.from_table(1.37)
    a = hypoid.sweep(case, parallel=True).dataset
    b = hypoid.sweep(case, parallel=False).dataset
    assert (a["fd_std"].values == b["fd_std"].values).all()


def test_sweep_many_equals_individual_sweeps():
    cases = [hypoid.LoadCase.from_table(tp) for tp in (1.37, 2.81)]
    w = hypoid.frequency_grid(0.8, 1.2, 0.02)
    many = hypoid.sweep_many(cases, w)
    for c, r in zip(cases, many):
        assert (r.dataset["fd_std"].values == hypoid.sweep(c, w).dataset["fd_std"].values).all()
