"""All boundary curves of one case over a frequency range: :func:`boundary_curves`."""
from __future__ import annotations

import numpy as np

from hypoid.analysis.cancellation import Cancelled, check
from hypoid.analysis.exact_boundary.curves import BoundaryCurves
from hypoid.analysis.exact_boundary.folds import (continue_orbit_curve, on_curve, seed_back_grazing,
                                                  seed_bifurcations)
from hypoid.analysis.exact_boundary.grazing import grazing_curve, grazing_value
from hypoid.analysis.exact_boundary.parameter import ParameterPath, check_interval, steps_of_settings
from hypoid.analysis.orbits import ShootingError
from hypoid.model.case import LoadCase
from hypoid.model.errors import ValidationError


def boundary_curves(case: LoadCase, w_min: float = 0.1, w_max: float = 2.5, parameter: str = "tp", *,
                    fixed_mesh: bool | None = None, table=None, extrapolate: bool = False, settings=None,
                    value_range=None, max_points: int = 200, grazing: bool = True,
                    period_doubling: bool = True, back_grazing: bool = True, branches=None,
                    cancelled=None) -> BoundaryCurves | None:
    """Grazing, back-side grazing, fold and period-doubling curves of ``case`` in (w, ``parameter``),
    with cusps.

    The folds and period doublings of the case's own periodic-orbit branches over
    ``[w_min, w_max]`` (:func:`hypoid.analysis.continuation.compute_branches`, or ``branches``) are
    each continued in ``parameter`` both ways until the curve leaves the frequency interval,
    the parameter's range (the table's load range for ``tp`` with the load-dependent mesh,
    unless ``extrapolate``) or ``value_range``, or closes.  A fold curve that passes a
    turning point in the parameter has a cusp there: the hysteresis loop of its two folds ends.
    The grazing curve of the contact orbit and its envelope complete the picture, and with
    ``back_grazing`` the curves where a branch orbit's p_min crosses -1 (single-sided impacts on
    one side, double-sided on the other), continued the same way; the largest parameter value
    at which a stable orbit on them touches the back flank is ``back_grazing_value``.

    ``cancelled()`` is asked at every step of the branches' and curves' continuations (each a
    few period maps; the branches' seed sweep runs whole); once it returns True the work stops
    and the result is None (a parameter change superseded it).
    """
    try:
        return _boundary_curves(case, w_min, w_max, parameter, fixed_mesh=fixed_mesh, table=table,
                                extrapolate=extrapolate, settings=settings, value_range=value_range,
                                max_points=max_points, grazing=grazing, period_doubling=period_doubling,
                                back_grazing=back_grazing, branches=branches, cancelled=cancelled)
    except Cancelled:
        return None


def _boundary_curves(case, w_min, w_max, parameter, *, fixed_mesh, table, extrapolate, settings, value_range,
                     max_points, grazing, period_doubling, back_grazing, branches, cancelled) -> BoundaryCurves:
    w_min, w_max = check_interval(w_min, w_max)
    path = ParameterPath(case, parameter, fixed_mesh=fixed_mesh, table=table, extrapolate=extrapolate)
    if not path.inside(path.value0):
        raise ValidationError(parameter, f"{path.value0} is outside the range {path.bounds}")
    n_min = steps_of_settings(settings)
    if value_range is not None:
        value_range = (float(value_range[0]), float(value_range[1]))
    out = BoundaryCurves(parameter=parameter, mode=path.mode, case=case, w_min=w_min, w_max=w_max)
    seeds, bs = seed_bifurcations(case, w_min, w_max, settings, branches, cancelled=cancelled)
    seeds = [(kind, orbit.w, orbit.x) for kind, orbit in seeds
             if period_doubling or kind != "period_doubling"]
    if back_grazing:
        seeds += [("back_grazing", w, x) for w, x in seed_back_grazing(bs)]
    back_tops = []
    for kind, w, x in seeds:
        if any(c.kind == kind and on_curve(c, w, path.value0, x) for c in out.curves):
            continue  # already on a continued curve (e.g. the other fold of the same loop)
        u0 = np.array([x[0], x[1], w, path.value0])
        try:
            curve, turns, _ = continue_orbit_curve(path, kind, u0, n_min=n_min, w_min=w_min, w_max=w_max,
                                                   lam_range=value_range, max_points=max_points,
                                                   cancelled=cancelled)
        except ShootingError as err:
            out.notes.append(f"{kind} at w = {w:.5g}: not continued ({err})")
            continue
        out.curves.append(curve)
        if kind == "fold":
            out.cusps += turns
        elif kind == "back_grazing":
            back_tops += [t for t in turns if t.observable]
        for why in curve.stop_reason.split("; "):
            if "left_table_range" in why:
                out.notes.append(f"a {kind} curve leaves the table's load range {path.bounds} and stops there "
                                 "(pass extrapolate=True to follow it further)")
    if back_tops:
        top = max(back_tops, key=lambda t: t.value)
        out.back_grazing_value, out.back_grazing_w = top.value, top.w
    if grazing:
        g_curves, gs = grazing_curve(path, w_min, w_max, n_min=n_min, cancelled=cancelled)
        out.curves = g_curves + out.curves
        check(cancelled)
        lam, w, reason = grazing_value(path, w_min, w_max, n_min=n_min)
        out.grazing_value, out.grazing_w = lam, w
        if reason:
            out.notes.append(f"grazing value not bracketed by the range {path.bounds}: {reason}")
    return out
