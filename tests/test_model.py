"""Model objects, Table 2 presets and their interpolation, validation of bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

import hypoid
from hypoid.model import layout as eq
from hypoid.numerics.equation import coefficients
from hypoid.model.errors import ValidationError
from hypoid.model.tables import MeshTable, default_table


def test_table2_presets_match_the_paper_rows():
    c = hypoid.LoadCase.from_table(1.37, zeta=0.02)
    assert c.tp == 1.37 and c.zeta == 0.02 and c.mesh.eta == pytest.approx(0.74)
    assert c.mesh.k.amplitudes == [pytest.approx(0.137)]
    assert c.mesh.k.phases == [pytest.approx(-0.37 * math.pi)]
    assert c.mesh.lambda_g.amplitudes == [pytest.approx(0.013)]
    assert c.mesh.e.phases == [pytest.approx(0.74 * math.pi)]
    assert c.fs == pytest.approx(1.74 * 1.37)


def test_interpolation_between_rows_is_shape_preserving():
    tps = np.linspace(0.99, 3.27, 200)
    ka = np.array([hypoid.LoadCase.from_table(t).mesh.k.amplitudes[0] for t in tps])
    # Table 2's k_a falls monotonically with load: PCHIP must not overshoot between rows
    assert np.all(np.diff(ka) <= 1e-12)
    assert ka.min() >= 0.0458 - 1e-12 and ka.max() <= 0.231 + 1e-12
    phik = np.array([hypoid.LoadCase.from_table(t).mesh.k.phases[0] for t in tps])
    assert np.all(np.abs(np.diff(phik)) < 0.05)  # continuous, no wrap-around jump


def test_phases_are_unwrapped_before_interpolating():
    import pandas as pd

    frame = pd.DataFrame({"tp": [1.0, 2.0], "eta": [0.7, 0.7], "k_a1": [0.1, 0.1],
                          "k_phase1_pi": [0.95, -0.95]})
    mid = MeshTable(frame).mesh_at(1.5).k.phases[0]
    # 0.95 pi -> -0.95 pi is a 0.1 pi step across pi, not a 1.9 pi swing through 0
    assert abs(abs(mid) - math.pi) < 0.1


def test_outside_the_table_is_an_error_unless_extrapolating():
    with pytest.raises(ValidationError, match="tp.*0.99, 3.27"):
        hypoid.LoadCase.from_table(3.5)
    c = hypoid.LoadCase.from_table(3.5, extrapolate=True)
    assert c.tp == 3.5 and c.mesh.k.amplitudes[0] > 0


def test_to_array_follows_the_documented_layout():
    c = hypoid.LoadCase.from_table(2.01).copy(k=([0.05, 0.01], [0.1, 0.2]))
    a = c.to_array()
    nh = 2
    assert a.shape == (eq.HEADER + 8 * nh,)
    assert a[eq.ZETA] == 0.04 and a[eq.TP] == 2.01 and a[eq.NHARM] == 2
    i = eq.harmonic_offset(eq.Q_K, 2, nh)
    assert a[i] == 0.01 and a[i + 1] == 0.2
    i = eq.harmonic_offset(eq.Q_E, 1, nh)
    assert a[i] == pytest.approx(0.49)
    assert a[eq.harmonic_offset(eq.Q_E, 2, nh)] == 0.0  # missing harmonic is zero


def test_coefficients_equal_the_series_definitions():
    c = hypoid.LoadCase.from_table(0.99).copy(k=([0.2, 0.03], [0.1, -1.0]))
    prm, w = c.to_array(), 0.8
    for t in (0.0, 1.3, 7.7):
        cc, F, k, dk, L, dL = coefficients(t, w, prm)
        lp = c.mesh.lambda_p(t, w)
        lg = c.mesh.lambda_g(t, w)
        assert k == pytest.approx(float(c.mesh.k(t, w)))
        assert L == pytest.approx((lp**2 + 0.74 * lg**2) / 1.74)
        assert cc == pytest.approx(L * k)
        e = c.mesh.e
        edd = -e.amplitudes[0] * w**2 * math.cos(w * t + e.phases[0])
        assert F == pytest.approx(c.tp * lp + 0.74 * c.tp * lg - edd)
        h = 1e-6
        assert dk == pytest.approx((coefficients(t + h, w, prm)[2] - coefficients(t - h, w, prm)[2]) / (2 * h), rel=1e-6)


@pytest.mark.parametrize("kwargs, field", [
    (dict(zeta=0.0), "zeta"), (dict(zeta=float("nan")), "zeta"), (dict(tp=-1.0), "tp"),
    (dict(tp=float("inf")), "tp"), (dict(coast_ratio=0.0), "coast_ratio"), (dict(zeta="a"), "zeta"),
])
def test_bad_case_fields_raise_a_validation_error_naming_the_field(kwargs, field):
    with pytest.raises(ValidationError) as err:
        hypoid.LoadCase(**kwargs)
    assert err.value.field == field and field in str(err.value)


@pytest.mark.parametrize("q, amps, phases, field", [
    ("k", [1.2], [0.0], "k.amplitudes[0]"), ("k", [0.6, 0.5], [0.0, 0.0], "k.amplitudes"),
    ("lambda_p", [-0.1], [0.0], "lambda_p.amplitudes[0]"), ("e", [0.1], [float("nan")], "e.phases[0]"),
    ("e", [0.1, 0.2], [0.0], "e.phases"),
])
def test_bad_harmonics_name_the_series_and_index(q, amps, phases, field):
    with pytest.raises(ValidationError) as err:
        hypoid.HarmonicSeries(q, amps, phases)
    assert err.value.field == field


def test_bad_solver_settings_are_validation_errors():
    with pytest.raises(ValidationError, match="steps_per_period"):
        hypoid.SolverSettings(steps_per_period=4)
    with pytest.raises(ValidationError, match="bogus"):
        hypoid.SolverSettings(bogus=1)
    with pytest.raises(ValidationError, match="method"):
        hypoid.sweep(hypoid.LoadCase(), [1.0], method="euler")
    with pytest.raises(ValidationError, match="frequencies"):
        hypoid.sweep(hypoid.LoadCase(), [0.5, -1.0])
    with pytest.raises(ValidationError, match="w_max"):
        hypoid.frequency_grid(2.0, 1.0, 0.1)


def test_default_table_ships_as_package_data():
    t = default_table()
    assert t.rows() == [0.99, 1.37, 2.01, 2.81, 3.27]
    assert t.nharm == {"lambda_p": 1, "lambda_g": 1, "k": 1, "e": 1}


def test_case_dict_round_trip():
    c = hypoid.LoadCase.from_table(1.7, zeta=0.03).copy(e=([0.4, 0.05], [1.0, 2.0]))
    d = hypoid.LoadCase.from_dict(c.to_dict())
    assert np.array_equal(d.to_array(), c.to_array())
