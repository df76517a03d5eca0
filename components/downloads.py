"""Downloads of the current sweep, generated in memory when clicked (nothing is written on the
server): CSV (one row per point and branch), netCDF (the full dataset with its attributes) and
the offline HTML report of the same run (``hypoid.reporting.case_report``).

They follow the units switch: in physical units the CSV has the SI columns of
``SweepResult.to_csv(units=...)``, the netCDF the physical twins and coordinates of
``SweepResult.to_physical`` and the report is drawn in Hz and N, all for the gear pair shown at the
run's Tp and ζ; the file names end in ``_physical``.
"""
from __future__ import annotations

import io

import numpy as np
import panel as pn
import param
from panel.viewable import Viewer

from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.reporting.case_report import report_file, report_filename

from .compute import SweepRunner
from .document import watch_behind_redraws
from .map_runner import MapRunner
from .parameters import table_of
from .units_controls import DisplaySettings


def csv_bytes(result, units=None) -> io.BytesIO:
    return io.BytesIO(result.to_csv(units=units).encode("utf-8"))


def netcdf_bytes(result, units=None) -> io.BytesIO:
    ds = result.to_physical(units.system) if units is not None and units.is_physical else result.dataset
    # netcdf4 engine without a path writes a diskless NETCDF4 file and returns its bytes
    # (10x faster here than the scipy engine's netCDF3, and keeps the int8 codes as bytes)
    return io.BytesIO(bytes(ds.to_netcdf(engine="netcdf4")))


def units_suffix(units) -> str:
    """What a file name adds for ``units``: nothing for the model's units, ``_physical`` else."""
    return "_physical" if units is not None and units.is_physical else ""


def file_stem(result, units=None) -> str:
    a = result.dataset.attrs
    return f"hypoid_sweep_tp{float(a['tp']):g}_zeta{float(a['zeta']):g}{units_suffix(units)}"


def run_units(display: DisplaySettings | None, result) -> DisplayUnits:
    """The units the files of ``result`` are written in: the switch's, with the gear pair at the
    run's own Tp and ζ (so the files' torque, Fs in N and system record match the case)."""
    if display is None or display.units != "physical":
        return DIMENSIONLESS
    case = result.case
    return DisplayUnits.physical(display.system_at(case.tp, case.zeta))


class DownloadsView(Viewer):
    """Three buttons; each builds its file from the run shown, in the units shown, when clicked."""

    runner = param.ClassSelector(class_=SweepRunner)
    display = param.ClassSelector(class_=DisplaySettings, doc="The units switch (None: dimensionless files)")
    map_runner = param.ClassSelector(class_=MapRunner, default=None, doc="The operating map (for the report)")

    def __init__(self, **kw):
        super().__init__(**kw)
        self.csv = pn.widgets.FileDownload(callback=self._csv, filename="hypoid_sweep.csv", label="Download CSV",
                                           color="primary", variant="outline", width=160)
        self.netcdf = pn.widgets.FileDownload(callback=self._netcdf, filename="hypoid_sweep.nc",
                                              label="Download netCDF", color="primary",
                                              variant="outline", width=160)
        self.report = pn.widgets.FileDownload(callback=self._report, filename="hypoid_report.html",
                                              label="Export report", color="primary",
                                              variant="outline", width=160)
        watch_behind_redraws(self.runner, ["run"], self._names)
        if self.display is not None:
            self.display.param.watch(self._names, ["units"])
        self._names()
        self._layout = pn.Row(self.csv, self.netcdf, self.report)

    def units(self) -> DisplayUnits:
        """The units of the files for the run shown."""
        return run_units(self.display, self.runner.run.result)

    def _names(self, *events) -> None:
        run = self.runner.run
        ok = run is not None
        self.csv.disabled = self.netcdf.disabled = self.report.disabled = not ok
        if ok:
            units = self.units()
            stem = file_stem(run.result, units)
            self.csv.filename, self.netcdf.filename = f"{stem}.csv", f"{stem}.nc"
            self.report.filename = report_filename(run.result).replace(".html", f"{units_suffix(units)}.html")

    def _csv(self):
        return csv_bytes(self.runner.run.result, self.units())

    def _netcdf(self):
        return netcdf_bytes(self.runner.run.result, self.units())

    def _report(self):
        # the same report as `hypoid report [--units physical]` for these settings, reusing the
        # jumps already located
        run, units = self.runner.run, self.units()
        return report_file(run.result, self.runner.jumps, units=units.kind, system=units.system,
                           mesh_table=table_of(run.key).describe(), operating_map=self._shown_map(run))

    def _shown_map(self, run):
        """The operating map the tab shows, if it is this run's (same damping, grid and table):
        the report then includes it as drawn, with its curves (else no map: computing one here
        would hold the download for a minute)."""
        ds = None if self.map_runner is None else self.map_runner.dataset
        if ds is None:
            return False
        same = (float(ds["zeta"]) == run.case.zeta and ds.attrs.get("mesh_table") == table_of(run.key).describe()
                and np.array_equal(ds["frequency"].values, run.result.frequency))
        return ds if same else False

    def __panel__(self):
        return self._layout
