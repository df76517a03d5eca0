"""hypoid: nonlinear time-varying gear mesh dynamics with backlash (after Wang & Lim 2011).

Quick use::

    import hypoid
    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    result = hypoid.sweep(case)                 # up and down, w = 0.1 .. 2.5
    result.to_dataset()                         # xarray.Dataset (direction, frequency)
    sim = hypoid.simulate(case, 0.95, from_w=1.1)   # steady time history on the down branch

The package is layered (docs/architecture.md); each layer imports only the ones before it:
``model`` ← ``numerics`` ← ``solve`` ← ``analysis`` ← ``studies`` / ``reporting`` / ``cli`` ←
``components`` (the dashboard).  Every public name below loads its layer on first use, so
``import hypoid`` is instant and ``import hypoid.model`` never pulls in numba.
"""
from hypoid._version import __version__

#: Public name -> (module, attribute).
_PUBLIC = {
    "ValidationError": ("hypoid.model.errors", "ValidationError"),
    "HarmonicSeries": ("hypoid.model.mesh", "HarmonicSeries"),
    "MeshParameters": ("hypoid.model.mesh", "MeshParameters"),
    "MeshTable": ("hypoid.model.tables", "MeshTable"),
    "default_table": ("hypoid.model.tables", "default_table"),
    "table_loads": ("hypoid.model.tables", "table_loads"),
    "LoadCase": ("hypoid.model.case", "LoadCase"),
    "PhysicalSystem": ("hypoid.model.units", "PhysicalSystem"),
    "ImpactType": ("hypoid.numerics.impact", "ImpactType"),
    "classify": ("hypoid.numerics.impact", "classify"),
    "SolverSettings": ("hypoid.solve.settings", "SolverSettings"),
    "SweepResult": ("hypoid.solve.results", "SweepResult"),
    "Simulation": ("hypoid.solve.results", "Simulation"),
    "frequency_grid": ("hypoid.solve.sweep", "frequency_grid"),
    "simulate": ("hypoid.solve.sweep", "simulate"),
    "poincare_section": ("hypoid.solve.sweep", "poincare_section"),
    "sweep": ("hypoid.solve.sweep", "sweep"),
    "sweep_many": ("hypoid.solve.sweep", "sweep_many"),
    "find_jumps": ("hypoid.analysis.jumps", "find_jumps"),
    "shoot": ("hypoid.analysis.orbits", "shoot"),
    "compute_branches": ("hypoid.analysis.continuation", "compute_branches"),
    "boundary_curves": ("hypoid.analysis.exact_boundary", "boundary_curves"),
    "basins": ("hypoid.analysis.basins", "basins"),
    "find_attractors": ("hypoid.analysis.basins", "find_attractors"),
    "critical_load": ("hypoid.analysis.exact_boundary", "critical_load"),
    "critical_loads": ("hypoid.analysis.exact_boundary", "critical_loads"),
    "critical_damping": ("hypoid.analysis.exact_boundary", "critical_damping"),
    "operating_map": ("hypoid.analysis.operating_map", "operating_map"),
    "case_report": ("hypoid.reporting.case_report", "case_report"),
    "report": ("hypoid.reporting.case_report", "case_report"),
}
_SUBPACKAGES = ("model", "numerics", "solve", "analysis", "studies", "reporting", "cli", "components")

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name):
    import importlib

    if name in _PUBLIC:
        module, attr = _PUBLIC[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"hypoid.{name}")
    raise AttributeError(f"module 'hypoid' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC) | set(_SUBPACKAGES))
