"""Largest Lyapunov exponents and the kind of motion of every sweep point (#18)."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.analysis.continuation import compute_branches
from hypoid.numerics.tangent import MOTION_NAMES, MOTION_NOT_CONVERGED, MOTION_PERIODIC
from reference import integrate

PERIODIC = MOTION_NAMES.index("periodic")


def exponent_at(case, w, x0, period):
    """The sweep's exponent at one frequency, started on a given orbit."""
    r = hypoid.sweep(case, [w], direction="up", x0=x0)
    pt = r.point("up", w)
    assert pt["converged"] == 1 and pt["period"] == period and pt["motion"] == PERIODIC
    return pt["lyapunov"]


@pytest.mark.parametrize("tp, w_min, w_max", [(2.01, 0.80, 1.10),
                                              pytest.param(0.99, 1.60, 2.10, marks=pytest.mark.slow)])
def test_periodic_exponent_equals_the_continuation_floquet_multiplier(tp, w_min, w_max):
    # Orbits the continuation found (shooting on the exact period-map Jacobian), one per impact
    # kind and period present: the sweep started on each must report ln|mu_max| / (m T).
    case = hypoid.LoadCase.from_table(tp)
    df = compute_branches(case, w_min, w_max).to_dataframe()
    df = df[df.stable & (df.mu_max < 0.999)]
    picked = df.groupby(["impact", "n_periods"]).nth(0)
    assert set(picked.impact) >= {"N1", "S1", "D"}
    if tp == 0.99:  # period-2 orbits too, among them the hidden period-2 rattle
        assert ((picked.n_periods == 2) & (picked.impact == "D")).any()
    for _, o in picked.iterrows():
        expected = np.log(o.mu_max) / (o.n_periods * 2 * np.pi / o.w)
        got = exponent_at(case, o.w, (o.p0, o.v0), int(o.n_periods))
        assert got == pytest.approx(expected, rel=1e-3), (o.impact, o.w)


def test_the_in_contact_mathieu_escape_is_not_called_chaos():
    # Tp 0.99 near w = 1.92 (up): the in-contact orbit is parametrically unstable; the sweep's
    # transient leaves it slowly, staying in contact for the whole window.  Its exponent is
    # positive and perfectly steady (an affine map), yet it is a transient, not chaos.
    case = hypoid.LoadCase.from_table(0.99)
    r = hypoid.sweep(case, hypoid.frequency_grid(1.80, 1.95, 0.01), direction="up")
    pt = r.point("up", 1.92)
    if pt["converged"]:
        pytest.skip("the point settled within max_periods on this grid")
    assert pt["impact_type"] is hypoid.ImpactType.N1 and pt["lyapunov"] > 0
    assert pt["motion"] == MOTION_NOT_CONVERGED


def test_exponents_are_in_the_csv_and_can_be_switched_off(tmp_path):
    case = hypoid.LoadCase.from_table(2.01)
    r = hypoid.sweep(case, [0.9, 0.95, 1.0])
    text = r.to_csv()
    assert text.splitlines()[0].endswith("impact,period,motion,lyapunov")
    assert ",periodic," in text
    r.save(tmp_path / "s.csv")
    back = hypoid.SweepResult.load(tmp_path / "s.csv").dataset
    np.testing.assert_array_equal(back["motion"].values, r.dataset["motion"].values)
    off = hypoid.sweep(case, [0.9, 0.95, 1.0], lyapunov_periods=0).dataset
    assert np.isnan(off["lyapunov"].values).all()
    assert (off["motion"].values == MOTION_PERIODIC).all()  # the steady-state test still decides


def reference_envelope(case, w, x0, blocks, per_block=20):
    """Largest |p| over each block of ``per_block`` periods of the DOP853 reference from x0."""
    T, x, env = 2 * np.pi / w, np.asarray(x0, float), []
    for _ in range(blocks):
        top = 0.0
        for _ in range(per_block):
            y, _ = integrate(case, w, [x[0], x[1], 0, 0, 0], 0.0, T, rtol=1e-9, atol=1e-9)
            x = y[:2]
            top = max(top, abs(x[0]))
        env.append(top)
    return np.array(env)


@pytest.mark.parametrize("steps", [256, 1024])
def test_growth_without_bound_is_diverged_not_chaos(steps):
    # Tp 0.99, zeta 0.01, up: the period-2 rattle's amplitude runs away near w = 1.8867 (747
    # half backlashes at 1.885); past it the large-amplitude (bilinear-stiffness) Mathieu
    # instability makes the response grow without bound at rate ~0.002, too slowly to reach
    # the blow-up bound in max_periods: its settled positive exponent once read as "chaotic".
    # The DOP853 reference from the sweep's own entry state decides: bounded at 1.885,
    # steadily growing at 1.8875; finer RK4 steps do not change the verdict.
    case = hypoid.LoadCase.from_table(0.99, zeta=0.01)
    r = hypoid.sweep(case, hypoid.frequency_grid(1.87, 1.8875, 0.0025), direction="up", steps_per_period=steps)
    bounded, grows = r.point("up", 1.885), r.point("up", 1.8875)
    assert bounded["motion"] == PERIODIC and bounded["p_max"] > 500
    assert grows["motion"] == MOTION_NAMES.index("diverged") and grows["status"] == 2
    assert grows["lyapunov"] > 1e-3  # the growth rate, kept
    if steps != 256:
        return
    x0 = (bounded["end_p"], bounded["end_v"])
    strobe_max = np.abs(r.branch("up")["sample_p"].sel(frequency=1.885, method="nearest").values).max()
    env = reference_envelope(case, 1.885, x0, 2)
    assert env[1] == pytest.approx(env[0], rel=0.02) and env[1] == pytest.approx(strobe_max, rel=0.02)
    env = reference_envelope(case, 1.8875, x0, 4)
    rate = np.log(env[3] / env[0]) / (60 * 2 * np.pi / 1.8875)
    assert np.all(np.diff(env) > 0) and rate > 1e-3, env


def test_chaotic_point_exponent_agrees_with_two_trajectory_dop853():
    # The one sustained chaotic window found (Tp 0.5, below the table: coefficients
    # extrapolated; zeta 0.005; w 0.62 up; bounded, p within 0.27..3.75; still chaotic with
    # 3,000 periods).  Independent estimate: Benettin's two trajectories with the DOP853
    # reference from the sweep's end state, the neighbour renormalised to 1e-8 every period.
    case = hypoid.LoadCase.from_table(0.5, zeta=0.005, extrapolate=True)
    w = 0.62
    pt = hypoid.sweep(case, hypoid.frequency_grid(0.1, w, 0.01), direction="up").point("up", w)
    assert pt["motion"] == MOTION_NAMES.index("chaotic") and pt["p_max"] < 10
    T, d0 = 2 * np.pi / w, 1e-8

    def period_map(z):
        return integrate(case, w, [z[0], z[1], 0, 0, 0], 0.0, T, rtol=1e-10, atol=1e-12)[0][:2]

    x = np.array([pt["end_p"], pt["end_v"]])
    y, total, n = x + [d0, 0.0], 0.0, 200
    for _ in range(n):
        x, y = period_map(x), period_map(y)
        d = np.linalg.norm(y - x)
        total += np.log(d / d0)
        y = x + (y - x) * d0 / d
    # finite-time exponents of a chaotic attractor scatter like 1 / sqrt(n) (RK4 two-trajectory
    # runs of 600 periods at 256 and 1024 steps: 0.050, 0.045; the sweep's window: 0.048)
    assert total / (n * T) == pytest.approx(pt["lyapunov"], rel=0.2)


def test_the_chaotic_window_reads_chaotic_from_every_nearby_start():
    """On a chaotic trajectory the two half-window estimates agree within the default tolerance
    (1e-3) by chance: from start states 1e-15 apart, 2 of 12 read 'chaotic' and 10 'not
    converged' at an exponent of ~0.05.  An exponent whose error is within a quarter of itself has
    a known sign, and is settled (tangent.SETTLED_FRACTION)."""
    case = hypoid.LoadCase.from_table(0.5, zeta=0.005, extrapolate=True)
    before = hypoid.sweep(case, hypoid.frequency_grid(0.1, 0.61, 0.01), direction="up").point("up", 0.61)
    x = np.array([before["end_p"], before["end_v"]])
    read = []
    for k in range(6):
        pt = hypoid.sweep(case, [0.61, 0.62], direction="up", x0=x * (1 + 1e-15 * (k - 3))).point("up", 0.62)
        read.append((MOTION_NAMES[int(pt["motion"])], round(float(pt["lyapunov"]), 4),
                     round(float(pt["lyapunov_error"]), 4)))
    assert [m for m, _, _ in read] == ["chaotic"] * 6, read
    assert all(0.04 < lam < 0.06 and err > 0 for _, lam, err in read), read
    assert sum(err > 1e-3 for _, _, err in read) >= 2, read  # what the absolute test alone left unsettled
