"""The solve layer: settings, sweeps with continuation, simulations, their results.

settings  SolverSettings (integrator, steps per period, tolerances)
sweep     sweep, sweep_many, simulate, frequency_grid
results   SweepResult, Simulation: xarray-backed results, files and tables
"""
