"""The model layer: what a gear pair and a load case are (no numba, no plotting).

errors    ValidationError (names the bad field)
params    validated param types (finite numbers, counts)
layout    the flat parameter array the kernels take
mesh      HarmonicSeries, MeshParameters: the four time-varying mesh quantities
tables    MeshTable: tooth-contact tables, PCHIP over load (Table 2 by default)
case      LoadCase: mesh, load, damping
units     PhysicalSystem: the SI gear pair behind the dimensionless case
display   DisplayUnits: labels and scales of every axis, dimensionless or physical
files     reading JSON/TOML documents with errors that name the file
"""
