"""hypoid: nonlinear time-varying gear mesh dynamics with backlash (after Wang & Lim 2011).

Quick use::

    import hypoid
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    result = hypoid.sweep(case)                 # up and down, w = 0.1 .. 2.5
    result.to_dataset()                         # xarray.Dataset (direction, frequency)
    sim = hypoid.simulate(case, 0.95, from_w=1.1)   # steady time history on the down branch
"""
from . import _numba_cache  # noqa: F401  (first: cache stamps must cover the whole package)
from .errors import ValidationError
from .impact import ImpactType, classify
from .model import HarmonicSeries, LoadCase, MeshParameters
from .solver import SolverSettings
from .sweep import Simulation, SweepResult, frequency_grid, simulate, sweep, sweep_many
from .tables import MeshTable, default_table, table_loads

__version__ = "0.1.0"

__all__ = [
    "HarmonicSeries", "ImpactType", "LoadCase", "MeshParameters", "MeshTable", "Simulation",
    "SolverSettings", "SweepResult", "ValidationError", "classify", "default_table",
    "frequency_grid", "simulate", "sweep", "sweep_many", "table_loads",
]

_LAZY_MODULES = {"report", "jumps", "boundary", "orbits", "continuation", "study", "units", "display", "paper", "exact_boundary"}
_LAZY_NAMES = {"find_jumps": "jumps", "case_report": "report", "shoot": "orbits",
               "compute_branches": "continuation", "PhysicalSystem": "units",
               "boundary_curves": "exact_boundary", "critical_load": "exact_boundary",
               "critical_loads": "exact_boundary", "critical_damping": "exact_boundary"}


def __getattr__(name):
    """Heavy parts (plotting, reports, dask) load on first use, so ``import hypoid`` stays fast."""
    import importlib

    if name in _LAZY_MODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _LAZY_NAMES:
        return getattr(importlib.import_module(f".{_LAZY_NAMES[name]}", __name__), name)
    raise AttributeError(f"module 'hypoid' has no attribute {name!r}")
