"""Downloads of the current sweep, generated in memory when clicked (nothing is written on the
server): CSV (one row per point and branch), netCDF (the full dataset with its attributes) and
the offline HTML report of the same run (``hypoid.report``)."""
from __future__ import annotations

import io

import panel as pn
import param
from panel.viewable import Viewer

from hypoid.report import report_file, report_filename

from .compute import SweepRunner
from .parameters import table_of


def csv_bytes(result) -> io.BytesIO:
    return io.BytesIO(result.to_csv().encode("utf-8"))


def netcdf_bytes(result) -> io.BytesIO:
    # netcdf4 engine without a path writes a diskless NETCDF4 file and returns its bytes
    # (10x faster here than the scipy engine's netCDF3, and keeps the int8 codes as bytes)
    return io.BytesIO(bytes(result.dataset.to_netcdf(engine="netcdf4")))


def file_stem(result) -> str:
    a = result.dataset.attrs
    return f"hypoid_sweep_tp{float(a['tp']):g}_zeta{float(a['zeta']):g}"


class DownloadsView(Viewer):
    """Two buttons; each builds its file from the run shown when clicked."""

    runner = param.ClassSelector(class_=SweepRunner)

    def __init__(self, **kw):
        super().__init__(**kw)
        self.csv = pn.widgets.FileDownload(callback=self._csv, filename="hypoid_sweep.csv", label="Download CSV",
                                           button_type="primary", button_style="outline", width=160)
        self.netcdf = pn.widgets.FileDownload(callback=self._netcdf, filename="hypoid_sweep.nc",
                                              label="Download netCDF", button_type="primary",
                                              button_style="outline", width=160)
        self.report = pn.widgets.FileDownload(callback=self._report, filename="hypoid_report.html",
                                              label="Export report", button_type="primary",
                                              button_style="outline", width=160)
        self.runner.param.watch(self._names, ["run"])
        self._names()
        self._layout = pn.Row(self.csv, self.netcdf, self.report)

    def _names(self, *events) -> None:
        run = self.runner.run
        ok = run is not None
        self.csv.disabled = self.netcdf.disabled = self.report.disabled = not ok
        if ok:
            stem = file_stem(run.result)
            self.csv.filename, self.netcdf.filename = f"{stem}.csv", f"{stem}.nc"
            self.report.filename = report_filename(run.result)

    def _csv(self):
        return csv_bytes(self.runner.run.result)

    def _netcdf(self):
        return netcdf_bytes(self.runner.run.result)

    def _report(self):
        # the same report as `hypoid report` for these settings, reusing the jumps already located
        run = self.runner.run
        return report_file(run.result, self.runner.jumps, mesh_table=table_of(run.key).describe())

    def __panel__(self):
        return self._layout
