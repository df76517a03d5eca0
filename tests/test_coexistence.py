"""Stable responses no sweep reaches (hypoid.analysis.coexistence), from real continuation runs: found
where the paper's procedure misses a coexisting rattle (Tp 0.99), not reported at the folds that
bound an ordinary hysteresis (Tp 2.01, 1.37); shown by the CLI and the dashboard's overlay."""
from __future__ import annotations

import json

import numpy as np
import panel as pn
import pytest

import hypoid
from hypoid.cli import main
from hypoid.analysis.coexistence import MARGIN, unreached_responses
from helpers import paper_branches

from hypoid.components.dashboard import Dashboard
from hypoid.components.parameters import SweepParameters


@pytest.fixture(scope="module")
def low_load():
    return hypoid.LoadCase.from_table(0.99), paper_branches(0.99, 1.6, 2.1)


def test_the_period_two_rattle_at_tp_0_99_is_reported_against_a_fine_sweep(low_load):
    case, bs = low_load
    result = hypoid.sweep(case, hypoid.frequency_grid(1.6, 2.1, 0.005))
    found = bs.unreached(result)
    assert len(found) == 1
    r = found[0]
    assert r.n_periods == 2 and r.impacts == ["D"] and r.fd_std_max > 10
    assert 1.70 < r.w_min < 1.85 and 1.87 < r.w_max < 1.95
    # at every reported frequency both sweep branches are far from it, and the orbit is stable there
    df = bs.to_dataframe()
    orbits = df[(df.branch == r.branch) & df.stable].sort_values("w")
    for w in r.frequencies:
        i = int(np.argmin(np.abs(result.frequency - w)))
        v = float(np.interp(w, orbits.w, orbits.fd_std))
        for d in ("up", "down"):
            s = float(result.branch(d)["fd_std"].values[i])
            assert abs(v - s) > MARGIN * max(v, s)
    # the seeding sweep of the branch set gives the same interval
    own = bs.unreached()
    assert len(own) == 1 and own[0].n_periods == 2
    assert abs(own[0].w_min - r.w_min) <= 0.01 and abs(own[0].w_max - r.w_max) <= 0.01


@pytest.mark.parametrize("tp, w_min, w_max", [(2.01, 0.8, 1.1), (1.37, 0.7, 1.0)])
def test_ordinary_hysteresis_is_not_reported(tp, w_min, w_max):
    """Both sweeps are on every stable orbit here; the one grid point next to Tp 1.37's down fold
    where the coarse down sweep already fell (w 0.81) is a sweep-step effect, not a hidden branch."""
    case = hypoid.LoadCase.from_table(tp)
    bs = paper_branches(tp, w_min, w_max)  # compute_branches(case, w_min, w_max)
    assert bs.folds()  # there is a hysteresis (two folds)
    result = hypoid.sweep(case, hypoid.frequency_grid(w_min, w_max, 0.01))
    assert unreached_responses(bs, result) == []


def test_branches_cli_reports_it(low_load, tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["branches", "--load", "0.99", "--w-min", "1.6", "--w-max", "2.1", "--output", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["unreached"]) == 1 and doc["unreached"][0]["n_periods"] == 2
    assert doc["unreached"][0] == low_load[1].unreached()[0].to_dict()
    assert "stable response no sweep reaches at w 1." in capsys.readouterr().err


def test_dashboard_overlay_status_warns_of_it():
    try:
        d = Dashboard(params=SweepParameters(tp=0.99, w_min=1.6, w_max=2.1), sync_url=False)
        d.spectra.orbits.enabled = True
        status = d.spectra.orbits.status
        assert "neither sweep reaches" in status and "period 2, D" in status
        d.params.tp = 2.01  # an ordinary case: no warning
        assert "orbits" in d.spectra.orbits.status and "neither sweep" not in d.spectra.orbits.status
    finally:
        pn.state.reset()
