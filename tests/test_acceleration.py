"""The Newton-accelerated steady state equals the stroboscopic one, and never takes an orbit the
sweep would not reach (issue #15)."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from helpers import paper_branches, paper_sweep
from hypoid.model.errors import ValidationError
from hypoid.numerics import follow
from hypoid.numerics.branch_sweep import sweep_branch
from hypoid.numerics.dopri5 import DP_CTRL
from hypoid.numerics.period_stats import NPS, PS_EVENTS
from hypoid.numerics.period_table import NO_UNIT_TABLE, steps_per_period, tabulate
from hypoid.numerics.rk4 import NO_JACOBIAN, rk4_period
from hypoid.numerics.runge_kutta import CTRL_ALPHA, CTRL_BETA, CTRL_REJECT, controller
from hypoid.numerics.solver_layout import STATUS_NOT_CONVERGED, STATUS_OK, ST_FD_STD, ST_IMPACT, ST_STATUS, S_ACCELERATE
from hypoid.numerics.steady import solve_frequency
from hypoid.numerics.tableau import DOPRI5, RK4, RK4_A, RK4_B, RK4_C
from hypoid.solve.settings import SolverSettings

PLAIN = SolverSettings(accelerate=False)
FAST = SolverSettings(accelerate=True)
CASES = [(tp, 0.04) for tp in (0.99, 1.37, 2.01, 2.81, 3.27)] + [(2.01, z) for z in (0.01, 0.02, 0.08)]


@pytest.mark.parametrize("tp, zeta", CASES, ids=[f"Tp{tp}-zeta{z}" for tp, z in CASES])
def test_accelerated_sweep_equals_the_stroboscopic_sweep(tp, zeta):
    case = hypoid.LoadCase.from_table(tp, zeta=zeta)
    plain = hypoid.sweep(case, settings=PLAIN)
    fast = paper_sweep(tp, zeta)  # hypoid.sweep(case, settings=FAST): the default, shared with other modules
    assert fast.settings.to_dict() == FAST.to_dict()
    spent = {}
    for d in ("up", "down"):
        a, b = plain.branch(d), fast.branch(d)
        for col in ("impact", "period", "status", "converged"):
            assert np.array_equal(a[col].values, b[col].values), (d, col)
        ok = a["status"].values == STATUS_OK
        for col in ("fd_std", "fd_mean"):
            x, y = a[col].values[ok], b[col].values[ok]
            assert np.all(np.abs(x - y) <= 1e-7 * np.abs(x)), (d, col, np.max(np.abs(x - y) / np.abs(x)))
        spent[d] = (a["transient_periods"].values.sum(), b["transient_periods"].values.sum())
    if tp < 3.0:  # impacting responses exist: there the shooting solution must have been taken
        assert all(f < 0.8 * p for p, f in spent.values()), spent


def test_newton_never_accepts_the_unstable_orbit_at_a_fold():
    from hypoid.analysis.orbits import newton_fixed_point

    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    branches = paper_branches(2.01, 0.8, 1.1)  # compute_branches(case, 0.8, 1.1), shared
    saddles = [o for o in branches.branches[0].points if not o.stable]
    # the saddle nearest the upper fold: the stable node there is close, Newton's favourite trap
    lo, hi = branches.folds()
    saddle = min(saddles, key=lambda o: abs(o.w - hi))
    mu, vec = np.linalg.eig(saddle.monodromy)
    assert np.max(np.abs(mu)) > 1.0
    unstable = np.real(vec[:, int(np.argmax(np.abs(mu)))])
    prm, w = case.to_array(), saddle.w
    start = saddle.x + 1e-3 * unstable / np.linalg.norm(unstable)
    # from there Newton on P(x) = x converges, to the saddle ...
    x, J, _ = newton_fixed_point(prm, w, start, 1, 256)
    assert np.max(np.abs(x - saddle.x)) < 1e-8 and np.max(np.abs(np.linalg.eigvals(J))) > 1.0
    # ... which the accelerated steady state must decline, following the transient instead
    fast, _, _ = solve_frequency(prm, w, start, FAST.to_array(), 0)
    plain, _, _ = solve_frequency(prm, w, start, PLAIN.to_array(), 0)
    assert fast[ST_STATUS] == plain[ST_STATUS] == STATUS_OK
    assert fast[ST_IMPACT] == plain[ST_IMPACT]
    assert abs(fast[ST_FD_STD] - plain[ST_FD_STD]) <= 1e-7 * plain[ST_FD_STD]
    assert abs(fast[ST_FD_STD] - saddle.fd_std) > 1e-3 * saddle.fd_std


def test_the_jacobian_option_leaves_the_period_map_and_its_statistics_unchanged():
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    prm, w = case.to_array(), 0.95
    n = steps_per_period(w, 256)
    h = 2 * np.pi / w / n
    table = tabulate(w, prm, n)
    start = np.array([0.3, 2.0])  # inside the gap, moving: the period has contact switches
    out = []
    for J in (NO_JACOBIAN, np.eye(2)):
        x, ps = start.copy(), np.empty(NPS)
        rk4_period(x, prm, w, h, table, np.zeros((3, n, 6)), np.zeros(3, np.int64), case.fs,
                   RK4_A, RK4_B, RK4_C, ps, np.zeros((0, 3)), 0, J)
        out.append((x, ps))
    assert out[0][1][PS_EVENTS] >= 1
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


def test_accelerate_must_be_a_bool():
    with pytest.raises(ValidationError):
        SolverSettings(accelerate=1)
    assert SolverSettings().accelerate is True
    assert SolverSettings(accelerate=False).to_array()[S_ACCELERATE] == 0.0


# -- jumps located from folds ------------------------------------------------------------------
@pytest.fixture(scope="module")
def sweeps_for_jumps():
    return {tp: paper_sweep(tp) for tp in (0.99, 1.37, 2.01)}  # hypoid.sweep(LoadCase.from_table(tp)), shared


def _by_fold(jump) -> bool:
    """Located by the fold, not by the bisection fallback: the bracket starts at the fold orbit."""
    return abs(jump.bracket[0] - jump.w_located) <= 1e-9


def _stable_orbit(case, settings, w, x, m):
    """(converged and stable, state) of Newton on P^m(x) = x at w from x."""
    y = np.array(x, float)
    ok, rho, _, _, _ = follow.orbit_at(case.to_array(), w, y, m, settings.to_array(), NO_UNIT_TABLE,
                                       np.empty((2, 2)), np.empty((m, 2)))
    return bool(ok and rho < 1.0), y


@pytest.mark.parametrize("tp", [0.99, 1.37, 2.01])
def test_jumps_located_at_folds_agree_with_fine_bisection(sweeps_for_jumps, tp):
    """The default (fold) location against a tol = 1e-4 bisection with fresh transients: the same
    jumps, kinds and impact types; where the fold located it, within 1e-4 -- or, just beyond a
    fold, the bisection is late because its points there do not converge (the transient lingers
    near the vanished orbit for more than max_periods), which is checked point by point."""
    from hypoid.analysis.jumps import find_jumps

    result = sweeps_for_jumps[tp]
    fold = find_jumps(result, refine=True)
    bisect = find_jumps(result, refine=True, tol=1e-4, locate="bisect")
    assert len(fold.jumps) == len(bisect.jumps) >= 2
    assert sum(map(_by_fold, fold.jumps)) >= 2
    settings = result.settings
    sa = settings.to_array()
    for a, b in zip(fold.jumps, bisect.jumps):
        assert (a.branch, a.kind, a.w_before, a.impact_before, a.impact_after) == \
               (b.branch, b.kind, b.w_before, b.impact_before, b.impact_after)
        if not _by_fold(a) or abs(a.w - b.w) <= 1e-4:
            continue
        sign = 1.0 if a.w_after > a.w_before else -1.0
        assert sign * (b.w - a.w) > 0, (a, b)  # the bisection leaves the branch late, never early
        # from the orbit nearest the fold, the points up to the bisection's jump never settle
        prm = result.case.to_array()
        x_fold = _orbit_near_fold(result, a)
        for w in np.linspace(a.w + sign * 2e-5, b.w, 4):
            stats, _, _ = sweep_branch(prm, np.array([w]), x_fold, sa)
            assert stats[0, ST_STATUS] == STATUS_NOT_CONVERGED, (a, w)


def _orbit_near_fold(result, jump):
    """The pre-jump sweep orbit followed to 1e-6 before the located fold (geometric steps: the
    orbit moves like the square root of the distance to the fold)."""
    b = result.branch(jump.branch)
    i = int(np.argmin(np.abs(result.frequency - jump.w_before)))
    x = np.array([float(b.end_p[i]), float(b.end_v[i])])
    m = int(b.period[i])
    sign = 1.0 if jump.w_after > jump.w_before else -1.0
    gap = abs(jump.w_located - jump.w_before)
    for w in jump.w_located - sign * np.geomspace(gap, 1e-6, 24)[1:]:
        ok, x = _stable_orbit(result.case, result.settings, w, x, m)
        assert ok, (jump, w)
    return x


@pytest.mark.parametrize("tp", [1.37, 2.01])
def test_located_folds_end_the_pre_jump_branch(sweeps_for_jumps, tp):
    """Independently of the locator's extrapolation: the pre-jump orbit, followed in small steps,
    is stable 1e-6 before each located fold with a multiplier close to +1, and Newton finds no
    stable orbit of that period near it 1e-5 beyond."""
    from hypoid.analysis.jumps import find_jumps

    result = sweeps_for_jumps[tp]
    located = [j for j in find_jumps(result, refine=True).jumps if _by_fold(j)]
    assert len(located) >= 2
    for jump in located:
        sign = 1.0 if jump.w_after > jump.w_before else -1.0
        m = int(result.branch(jump.branch).period[int(np.argmin(np.abs(result.frequency - jump.w_before)))])
        x = _orbit_near_fold(result, jump)
        J = np.empty((2, 2))
        follow.orbit_at(result.case.to_array(), jump.w_located - sign * 1e-6, x.copy(), m,
                        result.settings.to_array(), NO_UNIT_TABLE, J, np.empty((m, 2)))
        multipliers = np.linalg.eigvals(J)
        assert np.max(multipliers.real) > 0.97 and np.all(np.abs(multipliers) < 1.0), (jump, multipliers)
        beyond, _ = _stable_orbit(result.case, result.settings, jump.w_located + sign * 1e-5, x, m)
        assert not beyond, jump


def test_jump_sizes_at_folds_agree_with_the_transient(sweeps_for_jumps):
    """The amplitude after a fold jump, from the sweep's post-jump orbit followed back to the fold,
    against the fine bisection's (fresh transients) on the Tp 2.01 sweep: within 2 %."""
    from hypoid.analysis.jumps import find_jumps

    result = sweeps_for_jumps[2.01]
    fold = find_jumps(result, refine=True)
    bisect = find_jumps(result, refine=True, tol=1e-4, locate="bisect")
    for a, b in zip(fold.jumps, bisect.jumps):
        assert _by_fold(a)
        assert a.size_located == pytest.approx(b.size_located, rel=0.02), (a, b)


def test_fold_jump_declines_a_steep_flank():
    """The branch crosses the bracket continuously, at the sweep's own amplitudes: a flank."""
    from hypoid.analysis.jumps import fold_jump

    case = hypoid.LoadCase.from_table(2.01)
    r = hypoid.sweep(case, hypoid.frequency_grid(1.2, 1.4, 0.01), direction="up")
    b = r.branch("up")
    x = np.array([float(b.end_p[0]), float(b.end_v[0])])
    s = b.fd_std.values
    x_b = np.array([float(b.end_p[1]), float(b.end_v[1])])
    verdict = fold_jump(case.to_array(), r.settings.to_array(), 1.2, x, s[0], 1, 1.21, s[1], x_b)
    assert verdict["ok"] and not verdict["is_jump_shape"]


def test_orbit_std_is_the_newton_orbits_statistics_and_the_sweeps():
    """The follower solves its points without statistics and measures only the orbit it reports
    (:func:`follow.orbit_std`): that number is bit for bit the Fd STD of Newton's own last
    evaluation, and equals the sweep's stroboscopic window at converged points -- in contact
    (Tp 2.01, w 1.12) and through impacts (w 1.07, 0.92)."""
    case = hypoid.LoadCase.from_table(2.01)
    result = paper_sweep(2.01)
    prm, sa = case.to_array(), result.settings.to_array()
    b = result.branch("up")
    for w in (1.12, 1.07, 0.92):
        i = int(np.argmin(np.abs(result.frequency - w)))
        assert int(b.status[i]) == STATUS_OK and int(b.period[i]) == 1
        x0 = np.array([float(b.end_p[i]), float(b.end_v[i])])
        with_stats, without = x0.copy(), x0.copy()
        J1, J2, pts = np.empty((2, 2)), np.empty((2, 2)), np.empty((1, 2))
        ok1, rho1, det1, s1, _ = follow.orbit_at(prm, w, with_stats, 1, sa, NO_UNIT_TABLE, J1, pts)
        ok2, rho2, det2, s2, _ = follow.orbit_at(prm, w, without, 1, sa, NO_UNIT_TABLE, J2, pts, False)
        assert ok1 and ok2 and np.isnan(s2)
        assert np.array_equal(with_stats, without) and np.array_equal(J1, J2) and det1 == det2
        assert follow.orbit_std(prm, w, without, 1, sa, NO_UNIT_TABLE) == s1
        assert s1 == pytest.approx(float(b.fd_std[i]), rel=1e-7)


def test_a_carried_orbit_reaches_the_same_fold_with_fewer_periods():
    """Following the Tp 2.01 up branch's orbit 0.92 -> 0.93 (a flank) and carrying its end into
    0.93 -> 0.94 locates the fold where an uncarried follow from the sweep's state at 0.93 does
    (to 1e-8), and within the 1e-4 of a tol = 1e-4 bisection, with fewer periods integrated."""
    from hypoid.analysis.jump_location import NO_CARRY
    from hypoid.analysis.jumps import find_jumps

    result = paper_sweep(2.01)
    prm, sa = result.case.to_array(), result.settings.to_array()
    b = result.branch("up")
    k = {w: int(np.argmin(np.abs(result.frequency - w))) for w in (0.92, 0.93, 0.94)}
    x = {w: np.array([float(b.end_p[i]), float(b.end_v[i])]) for w, i in k.items()}
    first = np.zeros(follow.NFI)
    follow.follow_orbit(prm, sa, 0.92, x[0.92], 1, 0.93, x[0.93], 2, 3, 1e-4, first, NO_CARRY, NO_UNIT_TABLE)
    assert first[follow.FI_CODE] == follow.FOLLOW_REACHED and np.isfinite(first[follow.FI_W_PREV])
    s93 = float(b.fd_std[k[0.93]])
    carried, fresh = np.zeros(follow.NFI), np.zeros(follow.NFI)
    follow.follow_orbit(prm, sa, 0.93, x[0.93], 1, 0.94, x[0.94], 2, 3, 1e-4, carried, first, NO_UNIT_TABLE, s93)
    follow.follow_orbit(prm, sa, 0.93, x[0.93], 1, 0.94, x[0.94], 2, 3, 1e-4, fresh, NO_CARRY, NO_UNIT_TABLE, s93)
    assert carried[follow.FI_CODE] == fresh[follow.FI_CODE] == follow.FOLLOW_FOLD
    assert abs(carried[follow.FI_W] - fresh[follow.FI_W]) <= 1e-8
    assert carried[follow.FI_PERIODS] < fresh[follow.FI_PERIODS]
    bisect = [j for j in find_jumps(result, refine=True, tol=1e-4, locate="bisect").jumps if j.branch == "up"]
    assert len(bisect) == 1 and abs(bisect[0].w - carried[follow.FI_W]) <= 1e-4


# -- Dormand-Prince housekeeping ---------------------------------------------------------------
def test_dormand_prince_controller_comes_from_the_tableau():

    c = controller(DOPRI5.error_order)  # error estimate of order 4: exponents over 5
    assert c[CTRL_ALPHA] == 0.7 / 5 and c[CTRL_BETA] == 0.4 / 5 and c[CTRL_REJECT] == -1 / 5
    assert np.array_equal(c, DP_CTRL)
    assert controller(2)[CTRL_ALPHA] == 0.7 / 3
    with pytest.raises(ValueError):
        controller(RK4.error_order)  # no embedded estimate: nothing to control
    assert DOPRI5.fsal and not RK4.fsal


@pytest.mark.parametrize("tp", [0.99, 2.01])
def test_a_sweep_in_progress_chunks_equals_one_call(tp, monkeypatch):
    """With progress the kernel sweeps each branch in chunks (here all of ``PROGRESS_CHUNK``
    points); each point's first Newton solve is seeded from the two points before, across chunks
    too, so the result is the same bit for bit (the CLI and the dashboard report progress, the
    API not)."""
    import xarray as xr

    import hypoid.solve.sweep as sweep_module
    from hypoid.solve.sweep import PROGRESS_CHUNK

    monkeypatch.setattr(sweep_module, "PROGRESS_SECONDS", 0.0)  # every chunk the smallest
    case = hypoid.LoadCase.from_table(tp)
    w = hypoid.frequency_grid()
    assert w.size > 3 * PROGRESS_CHUNK
    reports = []
    chunked = hypoid.sweep(case, w, progress=reports.append, parallel=False)
    n_chunks = -(-w.size // PROGRESS_CHUNK)
    assert reports == 2 * ([PROGRESS_CHUNK] * (n_chunks - 1) + [w.size - PROGRESS_CHUNK * (n_chunks - 1)])
    one_call = hypoid.sweep(case, w).dataset
    # (``created`` is the second the dataset was made)
    xr.testing.assert_identical(chunked.dataset.drop_attrs(deep=False),
                                one_call.drop_attrs(deep=False))
    assert {k: v for k, v in chunked.dataset.attrs.items() if k != "created"} == \
        {k: v for k, v in one_call.attrs.items() if k != "created"}


def test_progress_chunks_after_the_first_are_sized_from_the_speed(monkeypatch):
    """The first chunk of a branch is ``PROGRESS_CHUNK`` points; the next is what the speed so far
    does in ``PROGRESS_SECONDS`` (a long target: the rest at once; none: the smallest chunks)."""
    import hypoid.solve.sweep as sweep_module
    from hypoid.solve.sweep import PROGRESS_CHUNK

    case = hypoid.LoadCase.from_table(2.01)
    w = hypoid.frequency_grid()
    for seconds, expected in [(1e9, [PROGRESS_CHUNK, w.size - PROGRESS_CHUNK]),
                              (0.0, [PROGRESS_CHUNK] * (w.size // PROGRESS_CHUNK) + [w.size % PROGRESS_CHUNK])]:
        monkeypatch.setattr(sweep_module, "PROGRESS_SECONDS", seconds)
        reports = []
        hypoid.sweep(case, w, direction="up", progress=reports.append)
        assert reports == expected, seconds
