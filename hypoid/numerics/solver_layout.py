"""The steady-state solver's flat arrays, their layouts in one place: the settings it takes
(``SolverSettings.to_array()``), the statistics it returns per frequency point, the status codes,
and the two thresholds every path of the solver shares (a blow-up; one stroboscopic point).

Plain data, no jitted code: numba freezes these constants into the compiled solver, so the file is
part of the package's cache stamp (``hypoid._numba_cache.FROZEN_DATA_MODULES``).
"""

# Solver settings array (flat float64, one documented order).
(S_METHOD, S_STEPS, S_RTOL, S_ATOL, S_SS_TOL, S_MIN_PERIODS, S_MAX_PERIODS, S_MAX_ORDER,
 S_WINDOW, S_SHORTCUT, S_HMAX_DIV, S_ACCELERATE, S_SAMPLES, S_LYAPUNOV, S_LYAPUNOV_TOL) = range(15)
NSETTINGS = 15
METHOD_RK4, METHOD_DOPRI5 = 0, 1

# Per-point statistics array.
(ST_FD_STD, ST_FD_MEAN, ST_FD_MIN, ST_FD_MAX, ST_P_MIN, ST_P_MAX, ST_IMPACT, ST_PERIOD,
 ST_TRANSIENT, ST_CONVERGED, ST_LFD_MEAN, ST_STATUS, ST_SWITCHES, ST_RESIDUAL, ST_LYAPUNOV,
 ST_LYAPUNOV_ERROR, ST_MOTION) = range(17)
NSTAT = 17
STAT_NAMES = ("fd_std", "fd_mean", "fd_min", "fd_max", "p_min", "p_max", "impact", "period",
              "transient_periods", "converged", "lfd_mean", "status", "switches_per_period",
              "residual", "lyapunov", "lyapunov_error", "motion")
STATUS_OK, STATUS_NOT_CONVERGED, STATUS_DIVERGED = 0, 1, 2
#: |p| beyond this (in half-backlash units) is a blow-up, not a response.
DIVERGENCE_BOUND = 1e6
#: Stroboscopic points of a period-m orbit closer than this (relative) count as one point.
DISTINCT_POINTS = 1e-6
