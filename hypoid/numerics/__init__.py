"""The numerics layer: the equation and the integrators (numba-jitted).

equation  coefficients, backlash f, contact damping g, Fd: the one place the equation is written
tableau   Butcher tableaux (RK4, Dormand-Prince 5(4)) as data
impact    impact types N1 N2 N3 S1 S2 D and the rules that classify them
kernels   RK stages, contact-switch location, fixed-step RK4 and adaptive DP5 period steppers
steady    steady state at one frequency (stroboscopic / affine fixed point) and branch sweeps
floquet   the exact RK4 period-map Jacobian (with saltation), shooting residuals
extrema   contact orbits and in-step extrema (grazing), period maps on a shared table
"""
from hypoid import _numba_cache  # noqa: F401  (before any jitted module: one cache stamp for them all)
