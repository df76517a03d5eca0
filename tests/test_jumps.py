"""Jump detection, classification and location; the paper's jump claims (Wang & Lim 2011).

All numbers come from real sweeps over the paper's w = 0.1 .. 2.5 (step 0.01) with the default
solver.  A full sweep takes ~0.1-0.3 s, its refinement about as much again.
"""
from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

import hypoid
from hypoid.numerics.branch_sweep import sweep_branch
from hypoid.numerics.solver_layout import ST_FD_STD
from hypoid.cli import main
from hypoid.analysis.jumps import find_jumps, refine_jump
from helpers import PAPER_LOADS, paper_jumps, paper_sweep
from reference import steady_reference

TOL = 1e-3


# ``sweeps`` (conftest.py): the five loads' default sweeps, shared with the other modules.
@pytest.fixture(scope="module")
def analyses(sweeps):
    """find_jumps of each default sweep (``paper_jumps``: cached for every module)."""
    return {tp: paper_jumps(tp) for tp in sweeps}


# -- the paper's claims ---------------------------------------------------------------------------
@pytest.mark.slow
def test_paper_tp099_several_jumps(analyses):
    a = analyses[0.99]
    assert len(a.on_branch("up")) >= 3 and len(a.on_branch("down")) >= 3
    assert len(a.hysteresis) >= 2
    assert {"softening", "hardening"} <= set(a.kinds())


@pytest.mark.slow
def test_paper_tp137_two_jumps_a_softening_one_below_a_hardening_one(analyses):
    a = analyses[1.37]
    for branch in ("up", "down"):
        jumps = sorted(a.on_branch(branch), key=lambda j: j.w)
        assert [j.kind for j in jumps] == ["softening", "hardening"]
        assert jumps[0].w < 0.9 < jumps[1].w  # softening below the primary resonance peak, hardening above
    assert a.n_jumps == 2


@pytest.mark.slow
def test_paper_tp201_only_a_softening_jump(analyses):
    a = analyses[2.01]
    (up,), (down,) = a.on_branch("up"), a.on_branch("down")
    assert up.kind == down.kind == "softening"
    # One hysteresis loop: the up sweep jumps up at its top end, the down sweep down at its bottom.
    assert up.std_after > up.std_before and down.std_after < down.std_before
    assert down.w_located < up.w_located
    assert a.hysteresis == [(down.w_located, up.w_located)]
    assert 0.87 < down.w_located < 0.90 and 0.92 < up.w_located < 0.95


@pytest.mark.slow
@pytest.mark.parametrize("tp", [2.81, 3.27])
def test_paper_no_jump_at_tp281_and_tp327(analyses, tp):
    assert analyses[tp].jumps == [] and analyses[tp].hysteresis == []


@pytest.mark.slow
@pytest.mark.parametrize("tp,expect_jump", [(0.99, True), (1.37, True), (2.01, True), (2.81, False), (3.27, False)])
def test_paper_criterion_std_above_fs_agrees_with_detection_on_all_five_loads(analyses, tp, expect_jump):
    a = analyses[tp]
    assert a.criterion_jump is expect_jump
    assert (a.max_std_over_fs > 1) is expect_jump
    assert a.criterion_agrees
    assert bool(a.criterion_frequencies) is expect_jump


@pytest.mark.slow
def test_contact_loss_without_jump_at_tp281_and_no_contact_loss_at_tp327(analyses, sweeps):
    # Tp 2.81: single-sided impacts (Fd trough = 0) but no jump -- contact loss alone does not
    # make a jump; Tp 3.27: teeth in contact throughout.
    assert analyses[2.81].contact_loss and not analyses[2.81].jumps
    assert int(sweeps[2.81].dataset["impact"].max()) == hypoid.ImpactType.S1
    assert not analyses[3.27].contact_loss
    assert all(analyses[tp].contact_loss for tp in (0.99, 1.37, 2.01))


@pytest.mark.slow
def test_paper_damping_study_tp201_std_falls_jumps_do_not_grow_mean_unchanged():
    zetas = (0.01, 0.02, 0.04, 0.08)
    results = [paper_sweep(2.01, zeta=z) for z in zetas]  # hypoid.sweep(LoadCase.from_table(2.01, zeta=z))
    found = [paper_jumps(2.01, zeta=z) for z in zetas]  # find_jumps(result)
    max_std = [a.max_std for a in found]
    n_jumps = [a.n_jumps for a in found]
    assert all(np.diff(max_std) < 0), max_std
    assert all(np.diff(n_jumps) <= 0), n_jumps
    assert n_jumps[2] == 1  # the paper's zeta = 0.04 case
    fs = results[0].fs
    means = np.array([r.dataset["fd_mean"].values for r in results])
    for m in means:
        assert np.median(np.abs(m - fs)) < 1e-3 * fs
    # Where every damping level keeps the teeth in contact, the mean is the same to 1 %.
    in_contact = np.all([(r.dataset["impact"] == hypoid.ImpactType.N1).all("direction").values for r in results], axis=0)
    assert in_contact.sum() > 200
    spread = means[:, :, in_contact].max(axis=0) - means[:, :, in_contact].min(axis=0)
    assert spread.max() < 1e-2 * fs


# -- detection is robust to the step --------------------------------------------------------------
def _branch_state(result, branch, w):
    p = result.point(branch, w)
    return np.array([p["end_p"], p["end_v"]]), p["fd_std"]


@pytest.mark.slow
def test_steep_flank_is_rejected_by_refinement_but_a_jump_persists(sweeps):
    # Tp 3.27's resonance flank changes STD by ~0.33 per 0.01 step (far above the jump floor),
    # Tp 2.01's up jump by ~2.3: refinement halves the step 5 times.
    r = sweeps[3.27]
    prm, sa = r.case.to_array(), r.settings.to_array()
    s = r.branch("up")["fd_std"].values
    i = int(np.argmax(np.abs(np.diff(s))))
    w = r.frequency
    assert abs(s[i + 1] - s[i]) > 2.5 * 0.02 * r.fs  # well above the candidate floor
    x, s_a = _branch_state(r, "up", w[i])
    flank = refine_jump(prm, sa, w[i], x, s_a, w[i + 1], s[i + 1], TOL)
    assert flank["ok"] and not flank["is_jump_shape"]
    shrink = abs(flank["w_hi"] - flank["w_lo"]) / (w[i + 1] - w[i])
    assert shrink <= 0.25 and flank["persistence"] < 1.5 * shrink  # the change shrinks like the step

    r = sweeps[2.01]
    x, s_a = _branch_state(r, "up", 0.93)
    jump = refine_jump(r.case.to_array(), r.settings.to_array(), 0.93, x, s_a, 0.94,
                       r.point("up", 0.94)["fd_std"], TOL)
    assert jump["ok"] and jump["is_jump_shape"] and jump["persistence"] > 0.8  # ... a jump's does not
    assert abs(jump["w_hi"] - jump["w_lo"]) <= TOL / 2


@pytest.mark.slow
@pytest.mark.parametrize("tp", [1.37, 2.01])
def test_refinement_located_frequency_stable_when_initial_step_is_halved(sweeps, tp):
    coarse = find_jumps(sweeps[tp])
    fine = find_jumps(hypoid.sweep(hypoid.LoadCase.from_table(tp), hypoid.frequency_grid(0.1, 2.5, 0.005)))
    assert len(coarse.jumps) == len(fine.jumps) > 0
    for a, b in zip(coarse.jumps, fine.jumps):
        assert (a.branch, a.kind) == (b.branch, b.kind)
        assert abs(a.w_located - b.w_located) <= TOL


@pytest.mark.slow
@pytest.mark.parametrize("tp", PAPER_LOADS)
def test_detection_is_the_same_on_a_five_times_coarser_grid(analyses, tp):
    # Step 0.05 makes every resonance flank look like a cliff; refinement still tells them apart.
    coarse = find_jumps(hypoid.sweep(hypoid.LoadCase.from_table(tp), hypoid.frequency_grid(0.1, 2.5, 0.05)))
    assert [(j.branch, j.kind) for j in coarse.jumps] == [(j.branch, j.kind) for j in analyses[tp].jumps]
    for a, b in zip(coarse.jumps, analyses[tp].jumps):
        assert abs(a.w_located - b.w_located) <= 3 * TOL


@pytest.mark.slow
def test_located_jump_agrees_with_a_brute_force_fine_continuation(sweeps):
    # Re-run the up branch of Tp 2.01 through 0.92 .. 0.95 with step 1e-4 and find the jump.
    r = sweeps[2.01]
    x, _ = _branch_state(r, "up", 0.92)
    w = np.round(np.arange(0.9201, 0.95, 1e-4), 10)
    stats, _, _ = sweep_branch(r.case.to_array(), w, x, r.settings.to_array())
    d = np.diff(stats[:, ST_FD_STD])
    k = int(np.argmax(np.abs(d)))
    assert d[k] > 1.5  # a real jump at this resolution
    (up,) = find_jumps(r).on_branch("up")
    assert abs(up.w_located - 0.5 * (w[k] + w[k + 1])) <= TOL


@pytest.mark.slow
def test_unrefined_detection_finds_the_same_jumps_on_the_default_grid(sweeps, analyses):
    for tp in PAPER_LOADS:
        quick = find_jumps(sweeps[tp], refine=False)
        assert [(j.branch, j.kind) for j in quick.jumps] == [(j.branch, j.kind) for j in analyses[tp].jumps]
        assert all(j.w_located is None for j in quick.jumps)
        for q, full in zip(quick.jumps, analyses[tp].jumps):
            assert min(q.w_before, q.w_after) - 2 * TOL <= full.w_located <= max(q.w_before, q.w_after) + 2 * TOL


def test_single_direction_sweep_has_jumps_but_no_hysteresis():
    r = hypoid.sweep(hypoid.LoadCase.from_table(2.01), hypoid.frequency_grid(0.8, 1.1, 0.01), direction="up")
    a = find_jumps(r)
    assert [j.branch for j in a.jumps] == ["up"] and a.hysteresis == []


# -- the API contract -----------------------------------------------------------------------------
@pytest.mark.slow
def test_to_dict_is_exactly_the_issue_schema_and_json(analyses):
    d = analyses[1.37].to_dict()
    assert set(d) == {"load", "zeta", "fs", "max_std", "criterion_jump", "contact_loss", "jumps", "hysteresis"}
    assert d["load"] == 1.37 and d["zeta"] == 0.04
    assert d["fs"] == pytest.approx(1.74 * 1.37)
    for j in d["jumps"]:
        assert set(j) == {"branch", "w_before", "w_after", "w_located", "std_before", "std_after", "kind"}
        assert j["branch"] in ("up", "down") and j["kind"] in ("softening", "hardening")
    assert all(len(h) == 2 and h[0] < h[1] for h in d["hysteresis"])
    assert json.loads(json.dumps(d)) == d


@pytest.mark.slow
def test_criterion_frequencies_and_max_std_over_fs_agree_with_the_dop853_reference(analyses, sweeps):
    """The STD > Fs criterion of Tp 2.01 checked against the independent DOP853 reference
    (tests/reference.py): the reference STD exceeds Fs at the first and last criterion
    frequency (on the branch that flags it) and stays below Fs on both branches at the grid
    neighbours just outside them; the reported max STD / Fs is the reference's ratio there."""
    a, r = analyses[2.01], sweeps[2.01]
    case = r.case
    fs = (1 + case.mesh.eta) * case.tp  # Fs from the case, not from the analysis
    assert a.fs == pytest.approx(fs, rel=1e-12)

    def ref_std(branch, w):
        p = r.point(branch, w)
        return steady_reference(case, w, (p["end_p"], p["end_v"]))[1]

    crit = a.criterion_frequencies
    assert 0 < len(crit) < 20
    grid = [float(w) for w in r.frequency]
    for w in (crit[0], crit[-1]):
        branch = max(r.directions, key=lambda b: r.point(b, w)["fd_std"])
        assert ref_std(branch, w) > fs, (branch, w)
    for w in (grid[grid.index(crit[0]) - 1], grid[grid.index(crit[-1]) + 1]):
        for branch in r.directions:
            assert ref_std(branch, w) < fs, (branch, w)
    # the largest response: where and on which branch, then its STD / Fs from the reference
    i, j = np.unravel_index(int(np.nanargmax(r.dataset["fd_std"].values)), r.dataset["fd_std"].shape)
    branch, w = str(r.dataset["direction"].values[i]), grid[j]
    assert w in crit
    assert a.max_std_over_fs == pytest.approx(ref_std(branch, w) / fs, rel=1e-5)
    assert 1 < a.max_std_over_fs < 3


@pytest.mark.slow
def test_bad_input_is_a_validation_error(sweeps):
    with pytest.raises(hypoid.ValidationError):
        find_jumps("not a sweep")
    with pytest.raises(hypoid.ValidationError, match="tol"):
        find_jumps(sweeps[2.01], tol=0)


@pytest.mark.slow
def test_saved_sweep_is_analysed_like_the_original(sweeps, analyses, tmp_path):
    sweeps[2.01].save(tmp_path / "s.nc")
    back = find_jumps(hypoid.SweepResult.load(tmp_path / "s.nc"))
    assert back.to_dict() == analyses[2.01].to_dict()
    # CSV keeps no case: refinement is impossible and says so.
    sweeps[2.01].save(tmp_path / "s.csv")
    with pytest.raises(hypoid.ValidationError, match="case_json"):
        find_jumps(hypoid.SweepResult.load(tmp_path / "s.csv"))


# -- command line ---------------------------------------------------------------------------------
def test_cli_jumps_writes_the_tp201_jumps(tmp_path, capsys):
    out = tmp_path / "j.json"
    assert main(["jumps", "--load", "2.01", "--output", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["load"] == 2.01 and d["criterion_jump"] is True and d["contact_loss"] is True
    assert [(j["branch"], j["kind"]) for j in d["jumps"]] == [("up", "softening"), ("down", "softening")]
    up, down = d["jumps"]
    assert (up["w_before"], up["w_after"]) == (0.93, 0.94) and (down["w_before"], down["w_after"]) == (0.89, 0.88)
    assert d["hysteresis"] == [[down["w_located"], up["w_located"]]]
    assert "softening" in capsys.readouterr().err


def test_cli_jumps_bad_input_exits_2_with_one_line(tmp_path, capsys):
    assert main(["jumps", "--load", "2.01", "--tol", "-1", "--output", str(tmp_path / "j.json")]) == 2
    assert main(["jumps", "--load", "2.01", "--output", str(tmp_path / "j.csv")]) == 2
    assert main(["jumps", "--load", "9", "--output", str(tmp_path / "j.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("error:") for line in err)


def test_console_script_hypoid_jumps_at_tp327_reports_no_jump(tmp_path):
    exe = shutil.which("hypoid")
    assert exe is not None
    out = tmp_path / "j.json"
    proc = subprocess.run([exe, "jumps", "--load", "3.27", "--w-min", "0.5", "--w-max", "1.5", "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(out.read_text())
    assert d["jumps"] == [] and d["hysteresis"] == []
    assert d["criterion_jump"] is False and d["contact_loss"] is False
    assert d["max_std"] < d["fs"]


def test_jumps_refined_one_branch_after_the_other_equal_the_two_thread_ones():
    """A map cell refines its up and down branches in turn (``parallel=False``; the cells fill
    the cores): at Tp 0.99 (folds followed and flips bisected) the jumps, brackets and verdicts
    are those of the two threads."""
    result = hypoid.sweep(hypoid.LoadCase.from_table(0.99))
    threads = hypoid.find_jumps(result).to_dict()
    serial = hypoid.find_jumps(result, parallel=False).to_dict()
    assert serial == threads and len(threads["jumps"]) >= 5


def test_bisection_probes_skip_the_exponent_and_locate_the_same_jump(monkeypatch):
    """refine_jump's re-runs read Fd STD and status only, so they run without the Lyapunov tangent
    (a probe that does not settle spends about half its time there); at Tp 0.99's flip on the up
    branch (the pre-jump point has not converged: bisected) the bracket is the same as with it."""
    import hypoid.analysis.jump_location as loc
    from hypoid.numerics.solver_layout import S_LYAPUNOV, STATUS_OK

    r = paper_sweep(0.99)
    b = r.branch("up")
    w = r.frequency
    i = int(np.argmin(np.abs(w - 1.91)))
    assert int(b.status[i + 1]) != STATUS_OK  # 1.92: the flip, not converged
    prm, sa = r.case.to_array(), r.settings.to_array()
    assert sa[S_LYAPUNOV] > 0
    args = (prm, sa, w[i + 1], np.array([float(b.end_p[i + 1]), float(b.end_v[i + 1])]), float(b.fd_std[i + 1]),
            w[i + 2], float(b.fd_std[i + 2]))
    seen = []
    real = loc._solve
    monkeypatch.setattr(loc, "_solve", lambda p, s, f, x: seen.append(s[S_LYAPUNOV]) or real(p, s, f, x))
    without = loc.refine_jump(*args)
    assert seen and set(seen) == {0.0}
    monkeypatch.setattr(loc, "_solve", lambda p, s, f, x: real(p, np.where(np.arange(s.size) == S_LYAPUNOV,
                                                                            sa[S_LYAPUNOV], s), f, x))
    with_exponent = loc.refine_jump(*args)
    assert without == with_exponent and without["ok"]
