"""The fixed-step kernel's per-frequency set-up equals the direct evaluation it replaces (#15).

The coefficient table comes from one unit-frequency table per step count, scaled to each frequency
(no cosine per frequency, one table for every frequency with the same step count), the
affine step maps from 2x2 stage algebra, and in-step extrema are solved for only where they can
change the period record.  A transient period keeps its regime record alone (mask and switch
count), and a steady window's records are completed by integrating its periods again.  Each is
checked here against the slow, direct path: the coefficients evaluated at the grid times, the
generic RK4 step applied to the origin and the unit vectors with coefficients evaluated at the
stage times, the Hermite extrema solved at every step, and every period's whole record.
"""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.model.layout import DAMPING_MODEL, ETA, HEADER, NHARM, TP, VISCOUS
from hypoid.numerics.equation import coefficient_row, coefficients, harmonic_phasors
from hypoid.numerics.impact import BIT_BACK, BIT_DRIVE, BIT_GAP
from hypoid.numerics.period_stats import (NPS, PS_EVENTS, PS_MASK, PS_PMAX, PS_PMIN, hermite_extrema,
                                          observe_step, observe_step_mask, reset_period_stats, window_statistics)
from hypoid.numerics.period_table import (NO_UNIT_TABLE, build_affine_maps, frequency_table, steps_per_period,
                                          tabulate, unit_table)
from hypoid.numerics.rk4 import NO_JACOBIAN, NO_RECORD, rk4_period
from hypoid.numerics.runge_kutta import direct_step, stage_workspace
from hypoid.numerics.solver_layout import (STATUS_NOT_CONVERGED, ST_FD_MAX, ST_FD_MEAN, ST_FD_MIN, ST_FD_STD,
                                           ST_IMPACT, ST_P_MAX, ST_P_MIN, ST_STATUS, ST_SWITCHES)
from hypoid.numerics.steady import complete_records, solve_frequency_sampled
from hypoid.numerics.impact import impact_from_mask
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C


def three_harmonic_case(viscous: bool = False) -> np.ndarray:
    """Table 2's Tp 2.01 case with three harmonics per mesh quantity (random amplitudes, phases)."""
    base = hypoid.LoadCase.from_table(2.01).to_array()
    rng = np.random.default_rng(7)
    nh = 3
    prm = np.concatenate([base[:HEADER], np.zeros(4 * 2 * nh)])
    prm[NHARM] = nh
    for q in range(4):
        for n in range(nh):
            i = HEADER + 2 * nh * q + 2 * n
            prm[i] = rng.uniform(0.005, 0.3) / (n + 1)
            prm[i + 1] = rng.uniform(-np.pi, np.pi)
    if viscous:
        prm[DAMPING_MODEL] = VISCOUS
    return prm


CASES = {"table2": hypoid.LoadCase.from_table(0.99).to_array(), "three_harmonics": three_harmonic_case(),
         "viscous": three_harmonic_case(viscous=True)}


def closed_form(prm, w, t):
    """The coefficients from the series as written, ``mean + sum_n a_n cos(n w t + phi_n)`` with
    numpy's cosine of the whole argument (docs/model.md), independent of the phasors."""
    nh = int(prm[NHARM])
    vals = []
    for q, mean in enumerate((1.0, 1.0, 1.0, 0.0)):
        v, dv, dd = mean, 0.0, 0.0
        for n in range(1, nh + 1):
            i = HEADER + 2 * nh * q + 2 * (n - 1)
            a, phi = prm[i], prm[i + 1]
            v += a * np.cos(n * w * t + phi)
            dv -= a * n * w * np.sin(n * w * t + phi)
            dd += a * (n * w) ** 2 * np.cos(n * w * t + phi)
        vals.append((v, dv, dd))
    (lp, dlp, _), (lg, dlg, _), (k, dk, _), (_, _, e_dd_neg) = vals
    eta, tp = prm[ETA], prm[TP]
    L = (lp * lp + eta * lg * lg) / (1 + eta)
    dL = 2 * (lp * dlp + eta * lg * dlg) / (1 + eta)
    return np.array([L * k, tp * lp + eta * tp * lg + e_dd_neg, k, dk, L, dL])


@pytest.mark.parametrize("name", list(CASES))
def test_coefficients_by_angle_addition_equal_the_closed_form_series(name):
    """The steppers evaluate the coefficients at switch and stage times from phasors (one cosine
    and sine per harmonic order, shared by the four quantities): the series as written, to
    rounding, at random times and frequencies, also at complex times (complex-step derivatives)."""
    prm = CASES[name]
    rng = np.random.default_rng(5)
    for _ in range(200):
        w, t = rng.uniform(0.1, 3.0), rng.uniform(0, 200.0)
        got = np.array(coefficients(t, w, prm))
        want = closed_form(prm, w, t)
        assert np.max(np.abs(got - want) / (1.0 + np.abs(want))) < 1e-12
        # d/dt by a complex step equals the rates dk and dL the series gives
        c = coefficients(t + 1e-30j, w, prm)
        assert abs(c[2].imag / 1e-30 - want[3]) <= 1e-9 * (1 + abs(want[3]))
        assert abs(c[4].imag / 1e-30 - want[5]) <= 1e-9 * (1 + abs(want[5]))


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("w", [0.13, 0.71, 1.0, 2.37])
def test_coefficient_table_equals_direct_evaluation_at_the_grid_times(name, w):
    prm = CASES[name]
    n = steps_per_period(w, 256)
    h = 2 * np.pi / w / n
    table = tabulate(w, prm, n)
    direct = np.empty_like(table)
    for j in range(table.shape[0]):
        coefficient_row(0.5 * h * j, w, prm, harmonic_phasors(prm), direct[j])
    scale = np.max(np.abs(direct), axis=0)
    assert np.max(np.abs(table - direct) / scale) < 1e-13


@pytest.mark.parametrize("name", list(CASES))
def test_one_unit_table_serves_every_frequency_of_its_step_count(name):
    """A sweep keeps one unit table while N holds: scaled to each of N = 256's frequencies (and to
    N = 768's from its own), it is the direct evaluation at that frequency's grid times."""
    prm = CASES[name]
    for n, ws in ((256, (1.0, 1.37, 2.5)), (768, (0.34, 0.41, 0.49))):
        unit = unit_table(prm, n)
        for w in ws:
            assert steps_per_period(w, 256) == n
            h = 2 * np.pi / w / n
            table = frequency_table(w, unit)
            direct = np.empty_like(table)
            for j in range(table.shape[0]):
                coefficient_row(0.5 * h * j, w, prm, harmonic_phasors(prm), direct[j])
            assert np.max(np.abs(table - direct) / np.max(np.abs(direct), axis=0)) < 1e-13


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("regime", [1, 0, -1])
def test_affine_maps_equal_the_generic_rk4_step_of_the_origin_and_unit_vectors(name, regime):
    prm = CASES[name]
    w = 0.83
    n = steps_per_period(w, 256)
    h = 2 * np.pi / w / n
    maps = np.zeros((n, 6))
    build_affine_maps(tabulate(w, prm, n), h, regime, prm, RK4_A, RK4_B, RK4_C, maps)
    stage_cf, K, ytmp, _ = stage_workspace(4)
    out = np.empty(5)
    worst = 0.0
    for step in range(0, n, 37):
        ends = []
        for start in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)):
            y = np.zeros(5)
            y[:2] = start
            direct_step(step * h, y, h, regime, w, prm, harmonic_phasors(prm), 0.0, RK4_A, RK4_B, RK4_C, stage_cf, K,
                        ytmp, out)
            ends.append(out[:2].copy())
        o, e1, e2 = ends
        expected = np.array([e1[0] - o[0], e2[0] - o[0], e1[1] - o[1], e2[1] - o[1], o[0], o[1]])
        worst = max(worst, float(np.max(np.abs(maps[step] - expected))))
    assert worst < 1e-13


def record_solving_every_step(ps, p0, v0, p1, v1, s, r):
    """The period record after one step with the Hermite extrema always solved for."""
    ps = ps.copy()
    lo, _, hi, _ = hermite_extrema(p0, v0 * s, p1, v1 * s)
    ps[PS_PMIN] = min(ps[PS_PMIN], lo)
    ps[PS_PMAX] = max(ps[PS_PMAX], hi)
    m = int(ps[PS_MASK])
    if r > 0 and lo < 1.0 or r < 0 and hi > -1.0:
        m |= BIT_GAP
    if r == 0 and hi >= 1.0:
        m |= BIT_DRIVE
    if r == 0 and lo <= -1.0:
        m |= BIT_BACK
    ps[PS_MASK] = m
    return ps


def test_in_step_extrema_skipped_only_where_solving_would_not_change_the_record():
    """Random steps whose ends lie in their regime and in the running record (as the kernel's do:
    every grid point and switch is observed): the skips leave exactly the record solving leaves,
    and the regime record's skips (no running p range) exactly its mask.
    Half of the steps are smooth (a chord close to the mean slope), where the monotone skip acts."""
    rng = np.random.default_rng(3)
    skipped = monotone = 0
    for trial in range(20000):
        r = int(rng.integers(-1, 2))
        inside = {1: lambda p: max(p, 1.0), 0: lambda p: min(max(p, -0.999), 0.999), -1: lambda p: min(p, -1.0)}[r]
        centre = {1: 1.0 + rng.exponential(0.05), 0: rng.uniform(-1, 1), -1: -1.0 - rng.exponential(0.05)}[r]
        p0 = inside(centre + rng.normal(0, 0.02))
        v0, v1 = rng.normal(0, 1.0, 2)
        s = 10 ** rng.uniform(-3, -1)
        if trial % 2:
            v1 = v0 * (1.0 + rng.normal(0, 0.3))
            p1 = p0 + 0.5 * (v0 + v1) * s * (1.0 + rng.normal(0, 0.2))
        else:
            p1 = p0 + rng.normal(0, 0.02)
        p1 = inside(p1)
        ps = np.zeros(NPS)
        reset_period_stats(ps)
        ps[PS_PMIN] = min(p0, p1) - abs(rng.normal(0, 0.01))
        ps[PS_PMAX] = max(p0, p1) + abs(rng.normal(0, 0.01))
        ps[PS_MASK] = float(rng.integers(0, 8))
        expected = record_solving_every_step(ps, p0, v0, p1, v1, s, r)
        got = ps.copy()
        observe_step(got, p0, v0, p1, v1, s, r)
        assert np.array_equal(got, expected), (trial, r, p0, v0, p1, v1, s)
        # the regime record's own skip (no p range): the same mask
        assert observe_step_mask(int(ps[PS_MASK]), p0, v0, p1, v1, s, r) == expected[PS_MASK], (trial, r)
        lo, _, hi, _ = hermite_extrema(p0, v0 * s, p1, v1 * s)
        skipped += lo >= ps[PS_PMIN] and hi <= ps[PS_PMAX]
        chord = p1 - p0
        monotone += bool(chord != 0.0 and 0.0 <= v0 * s / chord <= 3.0 and 0.0 <= v1 * s / chord <= 3.0)
    assert monotone > 3000  # the monotone steps occur in the sample
    assert skipped > 1000  # the cases the guard is for occur in the sample


#: Impacting points that never settle (Tp 0.99, zeta 0.01: one or two switches a period, some
#: periods grazing) and a settling one with back-side contact (Tp 0.99 at the paper's damping).
IMPACTING = [(0.99, 0.01, 1.7), (0.99, 0.01, 1.95), (0.99, 0.01, 0.8), (0.99, None, 1.1), (2.01, None, 1.45)]


def _period_setup(tp, zeta, w):
    case = hypoid.LoadCase.from_table(tp) if zeta is None else hypoid.LoadCase.from_table(tp, zeta=zeta)
    prm = case.to_array()
    n = steps_per_period(w, 256)
    table = frequency_table(w, unit_table(prm, n))
    return prm, 2 * np.pi / w / n, table, np.empty((3, n, 6)), np.zeros(3, dtype=np.int64), (1 + prm[ETA]) * prm[TP]


def test_regime_record_keeps_the_whole_records_mask_and_switches_and_the_same_trajectory():
    """Period after period of impacting transients, RK4 with the record's tail only
    (``ps[PS_MASK:]``) ends bit for bit where it ends with the whole record, with the same
    regimes visited and switch count; ``complete_records`` then gives such periods the whole
    record the direct run gathered, from their start states."""
    masks, switches = set(), 0
    for tp, zeta, w in IMPACTING:
        prm, h, table, maps, built, shift = _period_setup(tp, zeta, w)
        x_full = np.array([1.0 + shift, 0.0])
        x_tail = x_full.copy()
        n_periods = 60
        full = np.empty((n_periods + 1, NPS))
        tail = np.full((n_periods + 1, NPS), np.nan)
        strobe = np.empty((n_periods + 1, 2))
        for k in range(n_periods):
            strobe[k] = x_tail
            rk4_period(x_full, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, full[k], NO_RECORD, 0,
                       NO_JACOBIAN)
            rk4_period(x_tail, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, tail[k, PS_MASK:],
                       NO_RECORD, 0, NO_JACOBIAN)
            assert np.array_equal(x_tail, x_full), (tp, zeta, w, k)
            assert tail[k, PS_MASK] == full[k, PS_MASK] and tail[k, PS_EVENTS] == full[k, PS_EVENTS], (tp, w, k)
            assert np.all(np.isnan(tail[k, :PS_MASK]))  # the tail alone was written
            masks.add(int(full[k, PS_MASK]))
            switches += int(full[k, PS_EVENTS])
        kept = np.zeros(n_periods + 1, dtype=np.bool_)
        kept[::3] = True  # rows that already hold the whole record stay as they are
        tail[kept] = full[kept]
        complete_records(tail, kept, strobe, 5, n_periods, prm, w, h, table, maps, built, shift)
        assert np.array_equal(tail[5:n_periods], full[5:n_periods]), (tp, zeta, w)
        assert kept[5:n_periods].all()
    # drive contact, the gap and back contact all occur, alone and mixed, with switches
    assert {BIT_DRIVE, BIT_DRIVE | BIT_GAP, BIT_DRIVE | BIT_GAP | BIT_BACK} <= masks and switches > 300


def test_a_point_that_never_settles_reports_its_last_periods_whole_records():
    """The window of a point that does not converge (its records completed where the transient
    kept the regime record alone) gives the statistics of integrating its last 16 periods with
    whole records, from the start state the point's stroboscopic samples give, bit for bit."""
    settings = hypoid.SolverSettings(samples=32, lyapunov_periods=0).to_array()
    n_window = int(hypoid.SolverSettings().window_periods)
    for tp, zeta, w in [(0.99, 0.01, 1.7), (0.99, 0.01, 1.95), (0.99, 0.01, 2.05)]:
        prm, h, table, maps, built, shift = _period_setup(tp, zeta, w)
        samples = np.empty((32, 2))
        stats, x_end, _, _ = solve_frequency_sampled(prm, w, np.array([1.0 + shift, 0.0]), settings, 0, samples,
                                                     NO_UNIT_TABLE, 1, np.empty(0), np.empty(0))
        assert stats[ST_STATUS] == STATUS_NOT_CONVERGED, (tp, zeta, w)
        x = samples[-1 - n_window].copy()
        rows = np.empty((n_window, NPS))
        for j in range(n_window):
            rk4_period(x, prm, w, h, table, maps, built, shift, RK4_A, RK4_B, RK4_C, rows[j], NO_RECORD, 0,
                       NO_JACOBIAN)
        assert np.array_equal(x, x_end) and np.array_equal(x, samples[-1])
        std, mean, fdmin, fdmax, pmin, pmax, mask, per_period, _ = window_statistics(rows, 0, n_window, 2 * np.pi / w,
                                                                                    shift)
        assert [stats[ST_FD_STD], stats[ST_FD_MEAN], stats[ST_FD_MIN], stats[ST_FD_MAX], stats[ST_P_MIN],
                stats[ST_P_MAX], stats[ST_SWITCHES], stats[ST_IMPACT]] == \
            [std, mean, fdmin, fdmax, pmin, pmax, per_period, impact_from_mask(mask)], (tp, zeta, w)
