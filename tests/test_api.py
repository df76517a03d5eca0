"""The public names a user types: ``hypoid.solve.sweep``, ``hypoid.report(case)``, lazy heavy parts."""
from __future__ import annotations

import subprocess
import sys

import hypoid
from hypoid.reporting.offline import find_references


def test_report_is_callable_from_the_package():
    html = hypoid.report(hypoid.LoadCase.from_table(3.27), hypoid.frequency_grid(0.8, 1.2, 0.05), refine=False)
    assert html.lstrip().lower().startswith("<!doctype html") and "Tp" in html
    assert find_references(html) == []
    assert hypoid.reporting.case_report.case_report is hypoid.case_report


def test_lazy_names_resolve_to_their_modules():
    assert hypoid.find_jumps is hypoid.analysis.jumps.find_jumps
    assert hypoid.shoot is hypoid.analysis.orbits.shoot
    assert hypoid.PhysicalSystem is hypoid.model.units.PhysicalSystem


def test_import_hypoid_does_not_load_plotting_or_dask():
    code = "import sys, hypoid; print(any(m in sys.modules for m in ('panel', 'holoviews', 'bokeh', 'distributed')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
