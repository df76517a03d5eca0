"""Period-doubling cascades: from a period doubling of a period-n branch onto the period-2n
branch it gives birth to, and on through that branch's own doublings up to a maximum period.

At a period doubling the monodromy of ``P^n`` has the multiplier -1 with eigenvector ``e``; the
period-2n orbits born there are fixed points of ``P^2n`` close to ``x_pd +- eps e`` at a
frequency just beside ``w_pd`` (their distance from the period-n orbit grows like the square
root of ``|w - w_pd|``).  Branch switching tries a few such starts on both sides and keeps the
first that Newton turns into a genuine period-2n orbit (its ``P^n`` separation is not small),
then follows it by the same pseudo-arclength continuation as every other branch
(:class:`hypoid.analysis.continuation.Continuation`), both ways, with its bifurcations located.
"""
from __future__ import annotations

import numpy as np

from hypoid.analysis.continuation import Branch, BranchSet, Continuation, _covers, compute_branches
from hypoid.analysis.orbits import ShootingError, newton_fixed_point, param_array, steps_of
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError
from hypoid.numerics.floquet import shooting_system
from hypoid.solve.settings import resolve_settings

#: Frequency offsets from the doubling and start offsets along its eigenvector, tried in order.
OFFSETS_W = (1e-3, 3e-3, 1e-2)
OFFSETS_X = (0.03, 0.1, 0.3)
#: A period-2n solution closer than this (relative) to a period-n one is the period-n orbit.
MIN_SEPARATION = 1e-4


def flip_vector(J: np.ndarray) -> np.ndarray:
    """Unit eigenvector of the 2x2 monodromy ``J`` for its eigenvalue nearest -1."""
    mu, vec = np.linalg.eig(J)
    k = int(np.argmin(np.abs(mu + 1.0)))
    v = np.real(vec[:, k])
    return v / np.linalg.norm(v)


def switch_at_doubling(prm, n_min: int, bif, tol: float = 1e-11):
    """A period-2n orbit near the period doubling ``bif`` (of a period-n branch): ``(x, w)``
    or None when no start converges to a genuine period-2n orbit."""
    n = bif.orbit.n_periods
    x_pd = bif.orbit.x
    v = flip_vector(bif.orbit.monodromy)
    scale = 1.0 + float(np.max(np.abs(x_pd)))
    for dw in OFFSETS_W:
        for side in (+1.0, -1.0):
            w = bif.w + side * dw * bif.w
            for eps in OFFSETS_X:
                try:
                    x, _, _ = newton_fixed_point(prm, w, x_pd + eps * scale * v, 2 * n, n_min, tol)
                except ShootingError:
                    continue
                sep, _, _, _ = shooting_system(x.copy(), prm, w, n_min, n, 0.0)
                if np.max(np.abs(sep)) > MIN_SEPARATION * (1.0 + np.max(np.abs(x))):
                    return x, w
    return None


def follow_cascade(case: LoadCase, w_min: float, w_max: float, *, max_period: int = 8, branches: BranchSet | None = None,
                   settings=None, max_branches: int = 16, **options) -> BranchSet:
    """Branches of ``case`` over ``[w_min, w_max]`` with every period-doubling cascade followed
    up to period ``max_period`` (a power of two: 2, 4, 8, ...).

    Starts from ``branches`` (default: :func:`~hypoid.analysis.continuation.compute_branches`
    with periods up to 2); each period doubling of a branch of period n < ``max_period`` is
    switched onto its period-2n branch (:func:`switch_at_doubling`) unless a branch of that
    period already passes there, which is then continued and searched in turn.
    """
    if not isinstance(case, LoadCase):
        raise ValidationError("case", f"expected a LoadCase, got {type(case).__name__}")
    if isinstance(max_period, bool) or max_period not in (1, 2, 4, 8, 16, 32, 64):
        raise ValidationError("max_period", f"expected a power of two 1..64, got {max_period!r}")
    s = resolve_settings(settings)
    n_min = steps_of(s)
    prm = param_array(case)
    bs = branches if branches is not None else compute_branches(case, w_min, w_max, settings=s,
                                                                max_period=min(max_period, 2), **options)
    queue = list(range(len(bs.branches)))
    while queue and len(bs.branches) < max_branches:
        b = bs.branches[queue.pop(0)]
        if 2 * b.n_periods > max_period:
            continue
        for bif in b.bifurcations:
            if bif.type != "period_doubling" or len(bs.branches) >= max_branches:
                continue
            start = switch_at_doubling(prm, n_min, bif)
            if start is None:
                continue
            x, w = start
            if any(o.n_periods == 2 * b.n_periods and _covers(o, w, [x]) for o in bs.branches):
                continue
            cont = Continuation(prm, n_min, 2 * b.n_periods, **options)
            try:
                up = cont.run(x, w, w_min, w_max, +1)
                down = cont.run(x, w, w_min, w_max, -1)
            except ShootingError:
                continue
            bs.branches.append(Branch(points=down.points[:0:-1] + up.points,
                                      bifurcations=down.bifurcations[::-1] + up.bifurcations,
                                      n_periods=2 * b.n_periods,
                                      stop_reason=f"from the period doubling at w {bif.w:.5f}; "
                                                  f"down: {down.stop_reason}; up: {up.stop_reason}"))
            queue.append(len(bs.branches) - 1)
    return bs
