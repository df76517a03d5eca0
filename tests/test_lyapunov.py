"""Largest Lyapunov exponents and the kind of motion of every sweep point (#18)."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.analysis.continuation import compute_branches
from hypoid.numerics.tangent import MOTION_NAMES, MOTION_NOT_CONVERGED, MOTION_PERIODIC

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
