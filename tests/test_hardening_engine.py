"""Any input either runs to finite, flagged results or raises the project's ValidationError."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hypoid
from hypoid import ValidationError

anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10),
                     st.just("x"), st.none())
plausible = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e-300]))


def check_result(result):
    ds = result.dataset
    status = ds["status"].values
    assert set(np.unique(status)) <= {0, 1, 2}
    ok = status != 2
    for var in ("fd_std", "fd_mean", "p_min", "p_max"):
        assert np.all(np.isfinite(ds[var].values[ok])), var
    assert np.all(ds["impact"].values[~ok] == 0)  # diverged points carry no impact type


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tp=plausible, zeta=plausible, ka=plausible, ea=plausible, phik=plausible,
       w=st.lists(plausible, min_size=0, max_size=3), coast=plausible)
def test_property_sweep_inputs_run_or_raise_validation_error(tp, zeta, ka, ea, phik, w, coast):
    try:
        case = hypoid.LoadCase(tp=tp, zeta=zeta, coast_ratio=coast).copy(k=([ka], [phik]), e=([ea], [0.0]))
        result = hypoid.sweep(case, w, max_periods=40)
    except ValidationError as err:
        assert err.field
        return
    check_result(result)


@settings(max_examples=40, deadline=None)
@given(field=st.sampled_from(["steps_per_period", "rtol", "steady_tol", "max_periods", "min_periods",
                              "max_order", "window_periods", "method"]), value=anything)
def test_property_solver_settings_validate(field, value):
    try:
        s = hypoid.SolverSettings(**{field: value})
    except ValidationError as err:
        assert err.field == field or field in str(err)
        return
    assert np.all(np.isfinite(s.to_array()))


@settings(max_examples=40, deadline=None)
@given(tp=anything, extrapolate=st.booleans())
def test_property_table_lookup_runs_or_raises(tp, extrapolate):
    try:
        case = hypoid.LoadCase.from_table(tp, extrapolate=extrapolate)
    except ValidationError:
        return
    assert math.isfinite(case.tp) and case.mesh.k.amplitudes[0] >= 0


def test_extreme_case_is_flagged_not_silently_plotted():
    """Tiny damping and a huge transmission error: no point passes as a converged response."""
    case = hypoid.LoadCase.from_table(2.01, zeta=1e-6).copy(e=([50.0], [0.0]))
    ds = hypoid.sweep(case, [0.8, 1.0, 1.2], max_periods=100).dataset
    assert np.all(ds["status"].values != 0) and np.all(ds["converged"].values == 0)
    assert np.all(ds["period"].values == 0)


def test_diverged_point_is_flagged_and_the_sweep_continues_from_a_safe_state():
    # A negative-stiffness-like excursion is impossible with valid inputs, so drive the kernel
    # itself with a non-finite start: the point diverges, the next starts from the static state.
    case = hypoid.LoadCase.from_table(2.01)
    from hypoid.numerics.branch_sweep import sweep_branch
    from hypoid.numerics.solver_layout import STATUS_DIVERGED, STATUS_OK, ST_FD_STD, ST_IMPACT, ST_STATUS

    stats, ends, _ = sweep_branch(case.to_array(), np.array([1.0, 1.1]), np.array([np.inf, 0.0]),
                                  hypoid.SolverSettings().to_array())
    assert stats[0, ST_STATUS] == STATUS_DIVERGED and stats[0, ST_IMPACT] == 0
    assert stats[1, ST_STATUS] == STATUS_OK
    ref = hypoid.sweep(case, [1.1], direction="up").dataset["fd_std"].item()
    assert stats[1, ST_FD_STD] == pytest.approx(ref, rel=1e-8)


def test_oversized_sweep_is_refused():
    with pytest.raises(ValidationError, match="frequencies"):
        hypoid.sweep(hypoid.LoadCase(), np.linspace(0.1, 2.5, 300_000))
