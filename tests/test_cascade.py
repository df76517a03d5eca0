"""Period-doubling cascades (#18): branch switching at a period doubling onto the period-2n
branch born there, continued like every other branch."""
from __future__ import annotations

import numpy as np
import pytest

import hypoid
from hypoid.analysis.cascade import follow_cascade
from hypoid.analysis.continuation import compute_branches
from hypoid.analysis.orbits import period_map

CASE = hypoid.LoadCase.from_table(0.99)


@pytest.fixture(scope="module")
def period_one():
    return compute_branches(CASE, 1.85, 2.15, seed_step=0.01, max_period=1)


def test_the_period_two_branch_is_born_at_the_period_doubling(period_one):
    pds = [b.w for b in period_one.bifurcations if b.type == "period_doubling"]
    assert pds and all(b.n_periods == 1 for b in period_one.branches)
    bs = follow_cascade(CASE, 1.85, 2.15, max_period=4, branches=period_one)
    born = [b for b in bs.branches if b.n_periods == 2]
    assert born, [b.stop_reason for b in bs.branches]
    for b in born:
        # genuine period-2 orbits of the engine's map: P^2(x) = x, P(x) far from x
        for o in b.points[:: max(1, len(b.points) // 8)]:
            x2, _ = period_map(CASE, o.w, o.x, 2)
            x1, _ = period_map(CASE, o.w, o.x, 1)
            scale = 1 + np.max(np.abs(o.x))
            assert np.max(np.abs(x2 - o.x)) < 1e-9 * scale
            assert np.max(np.abs(x1 - o.x)) > 1e-4 * scale
        # the branch reaches the doubling it was switched from: its nearest orbit to a
        # period-doubling frequency is within the continuation's step there
        assert min(min(abs(o.w - w) for o in b.points) for w in pds) < 5e-3


def test_max_period_is_validated():
    with pytest.raises(hypoid.ValidationError, match="max_period"):
        follow_cascade(CASE, 1.85, 2.15, max_period=3)
