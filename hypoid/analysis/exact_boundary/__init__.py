"""The exact boundary between linear response, impacts and jumps (issue #16).

The paper asks where the response stops being linear and where it starts to jump.  Both answers
are curves of the periodic-orbit problem of the sweeps' RK4 period map, computed here exactly
(to the map's rounding, not to a sweep's grid):

* **Grazing** (linear -> impacting).  While the teeth stay in contact (p >= 1 all period) the
  equation is linear and the response is the linear orbit of :func:`hypoid.numerics.extrema.contact_orbit`.
  Its boundary is ``p_min(w, lambda) = 1`` (in-step Hermite extremum).  The curve is followed in
  (w, lambda) by pseudo-arclength; its envelope over w -- the largest lambda on it -- is the
  grazing value lambda_g: above it the response is linear at every frequency of the range.
* **Back-side grazing** (single-sided -> double-sided impacts).  The impacting orbit's in-step
  p_min over the period reaches -1: the shooting system with ``p_min + 1 = 0``, continued like
  the folds.  Its top in lambda (Tp_b for lambda = Tp) is where the back-side contact of the
  stable orbits on it ends.  (An orbit in back contact all period, max p = -1, the literal mirror
  of the drive side, does not occur for Tp > 0: the mean load holds its mean above -1.)
* **Folds** (impacting -> jumping).  The saddle-node points of the branch, continued in a second
  parameter on the shooting system ``P(x; w, lambda) - x = 0`` with the fold condition
  ``det(J - I) = 0`` (J the exact monodromy of :mod:`hypoid.numerics.floquet`): 3 equations in
  ``(p0, v0, w, lambda)``, a curve followed by pseudo-arclength.  The two folds of one hysteresis
  loop are the two halves of one smooth curve; where it turns in lambda they meet, the cusp, and
  the jump disappears: its lambda is the exact critical value (Tp* for lambda = Tp).
  Period-doubling curves are the same with ``det(J + I) = 0``.

The critical load is the cusp, not a bisection over sweeps: issue #16 quoted Tp*(0.04) in
[2.7225, 2.7263] from bisection; the cusp is at Tp* = 2.7165 (w 0.9824), Tp_g = 2.8961.  Fine
up/down sweeps show hysteresis at Tp 2.70 and none at 2.72: next to the cusp the single-valued
response is so steep that the jump detector flags its flank, so the bracket measures the
detector, not the end of the hysteresis (tests/test_exact_boundary.py asserts both sweeps).

``lambda`` is ``tp`` (by default with the table's load-dependent mesh for a case that comes from
a mesh table, or the case's own mesh held fixed), ``zeta``, ``eta`` or ``coast_ratio``.

Entry points: :func:`boundary_curves` (all curves of one case over a frequency range),
:func:`critical_load` / :func:`critical_loads` (Tp* and the grazing load against zeta, by
continuing the cusp itself in zeta) and :func:`critical_damping` (zeta* at a fixed load).

The package, one focused module each:

=============== ================================================================================
``parameter``   the parameter path ``lambda`` (:class:`ParameterPath`), frequency-interval checks
``arclength``   pseudo-arclength continuation shared by the curves (:class:`Arclength`)
``folds``       the fold / period-doubling / back-grazing shooting system, its curves and turns
``tracker``     a turning point (cusp, back-grazing top) continued in a second parameter
``grazing``     the grazing system, curve and envelope
``curves``      the results as data: :class:`BoundaryCurve`, :class:`Cusp`, :class:`BoundaryCurves`
``case_curves`` :func:`boundary_curves`: every curve of one case
``critical``    :func:`critical_loads` / :func:`critical_load` / :func:`critical_damping`
``margins``     a case's exact margins (the verdict sentence), the STD > Fs rule against the curves
=============== ================================================================================
"""
from __future__ import annotations

from hypoid.analysis.exact_boundary.arclength import Arclength
from hypoid.analysis.exact_boundary.case_curves import boundary_curves
from hypoid.analysis.exact_boundary.critical import CriticalLoad, critical_damping, critical_load, critical_loads
from hypoid.analysis.exact_boundary.curves import BoundaryCurve, BoundaryCurves, Cusp
from hypoid.analysis.exact_boundary.folds import (OrbitCurveSystem, continue_orbit_curve, seed_back_grazing,
                                                  seed_bifurcations)
from hypoid.analysis.exact_boundary.grazing import GrazingEnvelope, GrazingSystem, grazing_curve, grazing_value
from hypoid.analysis.exact_boundary.margins import (SHIPPED_SERIES, compare_criterion, exact_margins,
                                                    interp_series, margin_text, shipped_series)
from hypoid.analysis.exact_boundary.parameter import PARAMETERS, ParameterPath

__all__ = ["Arclength", "BoundaryCurve", "BoundaryCurves", "CriticalLoad", "Cusp", "GrazingEnvelope", "GrazingSystem",
           "OrbitCurveSystem", "PARAMETERS", "ParameterPath", "SHIPPED_SERIES", "boundary_curves", "compare_criterion",
           "continue_orbit_curve", "critical_damping", "critical_load", "critical_loads", "exact_margins",
           "grazing_curve", "grazing_value", "interp_series", "margin_text", "seed_back_grazing", "seed_bifurcations", "shipped_series"]
