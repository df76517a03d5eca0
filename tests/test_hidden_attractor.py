"""A finding beyond the paper: at Tp 0.99 near w = 1.88 a large stable period-2 response
coexists with the ones the sweeps show; continuation finds it, and both integrators confirm it."""
from __future__ import annotations

import numpy as np

import hypoid
from helpers import paper_branches


def test_stable_period_two_rattle_that_no_sweep_reaches_is_found_and_confirmed():
    case = hypoid.LoadCase.from_table(0.99)
    df = paper_branches(0.99, 1.6, 2.1).to_dataframe()  # compute_branches(case, 1.6, 2.1)
    big = df[(df.stable) & (df.n_periods == 2) & (df.fd_std > 10) & (df.w > 1.85) & (df.w < 1.89)]
    assert len(big) > 0
    orbit = big.iloc[len(big) // 2]
    w = float(orbit.w)
    sims = {m: hypoid.simulate(case, w, x0=(orbit.p0, orbit.v0), periods=2, method=m, max_periods=2000)
            for m in ("rk4", "dopri5")}
    for sim in sims.values():  # stays on it: a stable orbit, period 2, double-sided
        assert sim.period == 2 and sim.impact is hypoid.ImpactType.D
        assert abs(sim.stats["fd_std"] - orbit.fd_std) / orbit.fd_std < 1e-6
    assert abs(sims["rk4"].stats["fd_std"] - sims["dopri5"].stats["fd_std"]) / orbit.fd_std < 1e-6
    # neither sweep direction (the paper's procedure) gets near it
    swept = hypoid.sweep(case).dataset["fd_std"].sel(frequency=slice(1.84, 1.90))
    assert float(swept.max()) < 0.5 * float(orbit.fd_std)
    assert np.isfinite(swept.values).all()
