"""The paper's reported results (docs/model.md, "The paper's claims"), reproduced by full sweeps."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from helpers import PAPER_LOADS, paper_sweep
from hypoid import ImpactType

#: Full sweeps of all five paper loads (and a damping study): the long numerical runs.
pytestmark = pytest.mark.slow

# Figure 3 of the paper: band of the mean mesh force per load (axis ranges of the plots).
FIGURE3_BANDS = {0.99: (1.60, 1.80), 1.37: (2.25, 2.40), 2.01: (3.40, 3.60), 2.81: (4.80, 4.95),
                 3.27: (5.60, 5.80)}
#: The bands are read off the figure axes ("about"), so they get 0.1 % of slack.
BAND_SLACK = 1e-3


def test_paper_figure8_time_domain_sweeping_up_at_tp_2_01():
    """Fig. 8: sweeping up, w = 0.90 N1, 0.95 D, 1.00 S1, 1.05 S1, 1.10 N1."""
    r = paper_sweep(2.01)
    expected = {0.90: "N1", 0.95: "D", 1.00: "S1", 1.05: "S1", 1.10: "N1"}
    got = {w: r.point("up", w)["impact_type"].name for w in expected}
    assert got == expected


def test_paper_figure9_time_domain_sweeping_down_at_tp_2_01():
    """Fig. 9: sweeping down, w = 1.10 N1, 1.05 S1, 1.00 S1, 0.95 D, 0.90 D, 0.85 N1."""
    r = paper_sweep(2.01)
    expected = {1.10: "N1", 1.05: "S1", 1.00: "S1", 0.95: "D", 0.90: "D", 0.85: "N1"}
    got = {w: r.point("down", w)["impact_type"].name for w in expected}
    assert got == expected


def test_paper_figure9_reached_by_simulate_continuation_from_1_1():
    """simulate(from_w=1.1) sweeps down to the requested frequency, as Figure 9 does."""
    case = hypoid.LoadCase.from_table(2.01)
    down = {w: hypoid.simulate(case, w, from_w=1.1, periods=2).impact.name for w in (0.95, 0.90, 0.85)}
    assert down == {0.95: "D", 0.90: "D", 0.85: "N1"}
    # without continuation (from the static deflection) w = 0.90 lands on the no-impact branch
    assert hypoid.simulate(case, 0.90, periods=2).impact is ImpactType.N1


def test_paper_figure8_time_history_trough_signatures():
    """N1: Fd trough > 0; S1: Fd = 0 while the teeth are apart; D: back-side contact, Fd < 0.

    Note: with the paper's contact-only damping g = p' for |p| >= 1, Fd = k (2 zeta p' + p - 1)
    dips below zero just before the teeth separate (p -> 1 with p' < 0); the paper's plots do
    not resolve that spike, so its S1 trough reads as 0.  The stiffness part k f(p) is >= 0.
    """
    case = hypoid.LoadCase.from_table(2.01)
    sims = {w: hypoid.simulate(case, w, from_w=0.85, periods=4) for w in (0.90, 0.95, 1.00)}
    n1, d, s1 = sims[0.90], sims[0.95], sims[1.00]
    assert n1.impact is ImpactType.N1 and n1.fd.min() > 0.5 and n1.p.min() > 1
    assert s1.impact is ImpactType.S1 and -1 < s1.p.min() < 1
    apart = np.abs(s1.p) < 1
    assert apart.sum() > 10 and np.all(s1.fd[apart] == 0.0)
    zeta = case.zeta
    assert np.all(s1.fd[~apart] >= 2 * zeta * 1.1 * np.minimum(s1.dp[~apart], 0) - 1e-12)
    assert d.impact is ImpactType.D and d.p.min() < -1 and d.fd.min() < -0.5 and d.fd.max() > 5


@pytest.mark.parametrize("tp", PAPER_LOADS)
def test_mean_of_L_times_Fd_equals_Fs_at_every_converged_point(tp):
    """Averaging the equation over a period gives mean(L Fd) = Fs exactly.

    See docs/model.md, "Mean force identity".
    """
    ds = paper_sweep(tp).dataset
    fs = ds.attrs["fs"]
    ok = ds["status"].values == 0
    assert ok.mean() > 0.99
    err = np.abs(ds["lfd_mean"].values[ok] - fs) / fs
    assert err.max() < 1e-7, err.max()


@pytest.mark.parametrize("tp", PAPER_LOADS)
def test_paper_figure3_mean_mesh_force_stays_in_band(tp):
    """Fig. 3: the mean stays close to Fs, inside the plotted band.

    At Tp 0.99 the strongest double-sided impacts (near w = 0.94) pull the mean up to 9 % below
    Fs (docs/model.md, "Mean force identity": only the correlation of L with Fd moves it), below
    the paper's plotted axis (1.60); there we allow 3 % below the band, for double-sided points only.
    """
    ds = paper_sweep(tp).dataset
    lo, hi = FIGURE3_BANDS[tp]
    lo, hi = lo * (1 - BAND_SLACK), hi * (1 + BAND_SLACK)
    mean = ds["fd_mean"].values
    impact = ds["impact"].values
    inside = (mean >= lo) & (mean <= hi)
    if tp == 0.99:
        outside = ~inside
        assert np.all(impact[outside] == ImpactType.D)
        assert mean.min() >= 0.97 * FIGURE3_BANDS[0.99][0] and mean.max() <= hi
    else:
        assert inside.all(), (mean.min(), mean.max())


def test_paper_impact_kinds_per_load():
    """Tp 0.99: rich single and double-sided impacts; 1.37 fewer; 2.01 a few S1/D near the
    primary resonance; 2.81 single-sided only; 3.27 no impact at all."""
    counts = {}
    for tp in PAPER_LOADS:
        imp = paper_sweep(tp).dataset["impact"].values.ravel()
        counts[tp] = {t.name: int((imp == t).sum()) for t in ImpactType if t}
    impacting = {tp: c["S1"] + c["S2"] + c["D"] for tp, c in counts.items()}
    assert counts[0.99]["D"] > 0 and counts[0.99]["S1"] > 0
    assert impacting[0.99] > impacting[1.37] > impacting[2.01] > impacting[2.81] > impacting[3.27] == 0
    assert counts[2.81]["D"] == 0 and counts[2.81]["S1"] > 0
    assert counts[3.27]["N1"] == 2 * 241
    # 2.01: impacts only near the primary resonance
    ds = paper_sweep(2.01).dataset
    w_imp = np.broadcast_to(ds["frequency"].values, ds["impact"].shape)[ds["impact"].values != ImpactType.N1]
    assert w_imp.min() > 0.8 and w_imp.max() < 1.2


def test_more_load_means_lower_dynamic_to_static_ratio():
    """Fig. 2: the dynamic mesh force relative to the mean falls as the load rises."""
    ratios = [paper_sweep(tp).summary()["max_std_over_fs"] for tp in PAPER_LOADS]
    assert all(a > b for a, b in zip(ratios, ratios[1:])), ratios
