"""The numerics layer: the equation and the integrators (numba-jitted).

equation  coefficients, backlash f, contact damping g, Fd: the one place the equation is written
tableau   Butcher tableaux (RK4, Dormand-Prince 5(4)) as data
impact    impact types N1 N2 N3 S1 S2 D and the rules that classify them
regimes       the contact regimes and the rules for crossing between them
runge_kutta   generic RK stages and steps (tableau-driven), complex-step derivatives, PI controller
period_table  the RK4 grid of one period: coefficient table, per-regime affine step maps
period_stats  the per-period record (integrals, extrema, regimes visited) and window statistics
rk4           the fixed-step RK4 period: tabulated grid, located contact switches, exact Jacobian
dopri5        the adaptive Dormand-Prince 5(4) period: PI control, dense output, event location
steady    steady state at one frequency (stroboscopic / affine fixed point) and branch sweeps
floquet   the exact RK4 period-map Jacobian (with saltation), shooting residuals
extrema   contact orbits and in-step extrema (grazing), period maps on a shared table
"""
from hypoid import _numba_cache  # noqa: F401  (before any jitted module: one cache stamp for them all)
