"""The numerics layer: the equation and the integrators (numba-jitted).

equation          coefficients, backlash f, contact damping g, Fd: the one place the equation is written
tableau           Butcher tableaux (RK4, Dormand-Prince 5(4)) as data
impact            impact types N1 N2 N3 S1 S2 D and the rules that classify them
regimes           the contact regimes and the rules for crossing between them
runge_kutta       generic RK stages and steps (tableau-driven), complex-step derivatives, PI controller
period_table      the RK4 grid of one period: steps per period, coefficient table, affine step maps
period_stats      the per-period record (integrals, extrema, regimes visited) and window statistics
rk4               the fixed-step RK4 period: tabulated grid, located contact switches, exact Jacobian
dopri5            the adaptive Dormand-Prince 5(4) period: PI control, dense output, event location
solver_layout     the solver's flat arrays (settings in, statistics out) and status codes
contact_shortcut  an always-in-contact point solved from its affine period map's fixed point
newton_shooting   Newton on the shooting equation P^m(x) = x, and when its orbit may replace iterating
steady            steady state at one frequency (stroboscopic detection, the shortcuts above)
branch_sweep      a sweep branch: the frequencies in order, each from the previous end state
floquet           the exact RK4 period-map Jacobian (with saltation), shooting residuals
tangent           Lyapunov exponents and the kind of motion from the tangent dynamics
follow            a stable orbit followed in frequency up to its fold (jump location)
attraction        which attractor a batch of start states reaches
extrema           contact orbits and in-step extrema (grazing), period maps on a shared table
"""
from hypoid import _numba_cache  # noqa: F401  (before any jitted module: one cache stamp for them all)
