"""Solver settings: which stepper, its resolution or tolerances, and the steady-state test."""
from __future__ import annotations

import numpy as np
import param

from hypoid.model.errors import ValidationError
from hypoid.model.params import Count, Finite
from hypoid.numerics.solver_layout import (METHOD_DOPRI5, METHOD_RK4, NSETTINGS, S_ACCELERATE, S_ATOL, S_HMAX_DIV,
                                           S_LYAPUNOV, S_LYAPUNOV_TOL, S_MAX_ORDER, S_MAX_PERIODS, S_METHOD,
                                           S_MIN_PERIODS, S_RTOL, S_SAMPLES, S_SHORTCUT, S_SS_TOL, S_STEPS, S_WINDOW)

METHODS = {"rk4": METHOD_RK4, "dopri5": METHOD_DOPRI5}


class SolverSettings(param.Parameterized):
    """How each frequency point is integrated and when it counts as steady.

    Accuracy target of the defaults: Fd STD and mean within 1e-4 relative of an independent
    DOP853 reference at rtol 1e-11 (``tests/reference.py``).  Checked, for both methods, at
    points of the paper's sweeps covering every impact kind that occurs there (N1, S1, D) by
    ``tests/test_numerics.py::test_steady_fd_std_and_mean_agree_with_dop853_reference``
    (asserted at 1e-5); over the whole Tp 2.01 sweep rk4 and dopri5 agree to 1e-6
    (``test_rk4_and_dopri5_sweeps_agree_everywhere_at_tp_2_01``, same file).
    """

    method = param.Selector(default="rk4", objects=list(METHODS),
                            doc="rk4: fixed step h = T/N on tabulated coefficients (fast); "
                                "dopri5: adaptive Dormand-Prince 5(4) with PI control (reference-grade)")
    steps_per_period = Count(256, bounds=(16, 65536),
                             doc="RK4 steps per mesh period N at w >= 1 (below w = 1 the count grows "
                                 "as ceil(1/w) N so the step stays <= 2 pi / N); also the sampling "
                                 "of recorded time histories [–]")
    rtol = Finite(1e-9, bounds=(1e-14, 1e-2), doc="dopri5 relative tolerance [–]")
    atol = Finite(1e-11, bounds=(1e-16, 1e-2), doc="dopri5 absolute tolerance [half backlash b]")
    steady_tol = Finite(1e-9, bounds=(1e-14, 1e-2),
                        doc="Stroboscopic convergence: state change over m periods below steady_tol (1 + |x|) [–]")
    min_periods = Count(4, bounds=(2, 100000), doc="Minimum transient periods before testing convergence [periods]")
    max_periods = Count(500, bounds=(4, 100000), doc="Maximum transient periods; beyond, the point is 'not converged' [periods]")
    max_order = Count(8, bounds=(1, 64), doc="Largest period (in mesh cycles) detected as periodic [periods]")
    window_periods = Count(16, bounds=(1, 10000), doc="Averaging window for points that never converge [periods]")
    contact_shortcut = param.Boolean(True, doc="Solve always-in-contact points from the affine period map "
                                               "(only when provably equivalent to iterating)")
    accelerate = param.Boolean(True, doc="rk4: at impacting points, solve the shooting equation P^m(x) = x "
                                         "(m = 1, 2) by Newton with the exact Jacobian of the period map "
                                         "from the first transient periods, accepted only for a stable orbit "
                                         "the transient is approaching; False: iterate to the stroboscopic "
                                         "test only (bit for bit the previous engine)")
    hmax_divisor = Count(16, bounds=(2, 10000), doc="dopri5 maximum step = min(T, 2 pi) / hmax_divisor [–]")
    samples = Count(32, bounds=(0, 4096),
                    doc="Stroboscopic samples kept per sweep point: (p, p') at t = kT for the last "
                        "K mesh periods of the steady window (the bifurcation diagram) [periods]")
    lyapunov_periods = Count(256, bounds=(0, 100000),
                             doc="rk4: periods of tangent dynamics behind the largest Lyapunov exponent "
                                 "of a point that does not settle (the last ones the steady-state loop "
                                 "integrates, after 32 aligning ones; a periodic point's comes from its "
                                 "monodromy); 0: no exponents [periods]")
    lyapunov_tol = Finite(1e-3, bounds=(1e-9, 1.0),
                          doc="An exponent has settled when its estimates over either half of the tangent "
                              "window agree with the whole window's within this (or within a quarter of the "
                              "exponent: its sign is then known); beyond +-tol a settled exponent is "
                              "chaotic / periodic, within it quasi-periodic [1 / dimensionless time]")

    def __init__(self, **params):
        unknown = set(params) - set(self.param) 
        if unknown:
            raise ValidationError(sorted(unknown)[0], f"unknown solver setting; expected one of {sorted(p for p in self.param if p != 'name')}")
        if "method" in params and params["method"] not in METHODS:
            raise ValidationError("method", f"unknown method {params['method']!r}; expected one of {list(METHODS)}")
        for flag in ("contact_shortcut", "accelerate"):
            if flag in params and not isinstance(params[flag], bool):
                raise ValidationError(flag, f"expected True or False, got {params[flag]!r}")
        super().__init__(**params)
        if self.min_periods > self.max_periods:
            raise ValidationError("min_periods", f"{self.min_periods} exceeds max_periods = {self.max_periods}")

    def to_array(self) -> np.ndarray:
        a = np.zeros(NSETTINGS)
        a[S_METHOD] = METHODS[self.method]
        a[S_STEPS] = self.steps_per_period
        a[S_RTOL] = self.rtol
        a[S_ATOL] = self.atol
        a[S_SS_TOL] = self.steady_tol
        a[S_MIN_PERIODS] = self.min_periods
        a[S_MAX_PERIODS] = self.max_periods
        a[S_MAX_ORDER] = self.max_order
        a[S_WINDOW] = self.window_periods
        a[S_SHORTCUT] = 1.0 if self.contact_shortcut else 0.0
        a[S_HMAX_DIV] = self.hmax_divisor
        a[S_ACCELERATE] = 1.0 if self.accelerate else 0.0
        a[S_SAMPLES] = self.samples
        a[S_LYAPUNOV] = self.lyapunov_periods
        a[S_LYAPUNOV_TOL] = self.lyapunov_tol
        return a

    def to_dict(self) -> dict:
        return {p: getattr(self, p) for p in self.param if p != "name"}

    def copy(self, **overrides) -> "SolverSettings":
        return SolverSettings(**{**self.to_dict(), **overrides})


def resolve_settings(settings: SolverSettings | None = None, method: str | None = None, **overrides) -> SolverSettings:
    """Settings from an object, a method name and keyword overrides (``None`` values ignored)."""
    if method is not None:
        if method not in METHODS:
            raise ValidationError("method", f"unknown method {method!r}; expected one of {list(METHODS)}")
        overrides["method"] = method
    overrides = {k: v for k, v in overrides.items() if v is not None}
    base = settings if settings is not None else SolverSettings()
    return base.copy(**overrides) if overrides else base
