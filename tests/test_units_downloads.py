"""The dashboard's downloads follow the units switch (issue #8), without a browser: switch the units,
call the download callbacks, parse the bytes and compare with the API (``to_csv(units=...)``,
``to_physical``, ``report_file(units=, system=)``); nothing is recomputed."""
from __future__ import annotations

import io
import json

import netCDF4
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from hypoid.model.units import PhysicalSystem
from helpers import embedded_json


def _netcdf(raw: bytes) -> xr.Dataset:
    with netCDF4.Dataset("inmemory.nc", memory=raw) as nc:
        return xr.open_dataset(xr.backends.NetCDF4DataStore(nc)).load()


def _csv(download) -> pd.DataFrame:
    return pd.read_csv(io.BytesIO(download().getvalue()))


def test_downloads_follow_the_units_switch(dashboard):
    d = dashboard
    run = d.runner.run
    result = run.result
    d.display.units = "physical"
    pair = PhysicalSystem.table1().at_tp(2.01)  # the pair shown, at the run's Tp (ζ 0.04)
    names = (d.downloads.csv.filename, d.downloads.netcdf.filename, d.downloads.report.filename)
    assert names == ("hypoid_sweep_tp2.01_zeta0.04_physical.csv", "hypoid_sweep_tp2.01_zeta0.04_physical.nc",
                     "hypoid_report_tp2.01_zeta0.04_physical.html")
    # CSV: the API's physical CSV, column for column
    pd.testing.assert_frame_equal(_csv(d.downloads._csv), pd.read_csv(io.StringIO(result.to_csv(units=pair))))
    assert "fd_std_N" in _csv(d.downloads._csv).columns
    # netCDF: the physical twins and coordinates of to_physical, and the pair in the attributes
    ds, ref = _netcdf(d.downloads._netcdf().getvalue()), result.to_physical(pair)
    for name in ("fd_std_N", "fd_mean_N", "p_max_um", "fd_std", "impact"):
        np.testing.assert_array_equal(ds[name].values, ref[name].values)
    np.testing.assert_array_equal(ds["mesh_hz"].values, ref["mesh_hz"].values)
    np.testing.assert_array_equal(ds["pinion_rpm"].values, ref["pinion_rpm"].values)
    assert ds.attrs["system_json"] == ref.attrs["system_json"] and ds.attrs["fs_N"] == ref.attrs["fs_N"]
    # the report: physical axes and the pair's table, the jumps already located
    page = d.downloads._report().getvalue().decode("utf-8")
    data = embedded_json(page, "hypoid-report")
    assert data["units"] == "physical" and data["system"] == pair.to_dict()
    assert data["jumps"] == json.loads(json.dumps(d.runner.jumps.to_dict()))
    assert "mesh frequency (Hz)" in page and "Physical gear pair (SI)" in page
    assert data["mesh_table"].startswith("table2.csv")
    assert d.runner.run is run  # nothing recomputed

    # another pair: the files follow its scales (a mesh twice as stiff: force scale x 2)
    d.units_controls.inputs["kmm"].value = 4e8
    np.testing.assert_allclose(_csv(d.downloads._csv)["fd_std_N"],
                               pd.read_csv(io.StringIO(result.to_csv(units=pair)))["fd_std_N"] * 2, rtol=1e-9)

    # back to the model's units: the dimensionless files and names of before
    d.display.units = "dimensionless"
    assert d.downloads.csv.filename == "hypoid_sweep_tp2.01_zeta0.04.csv"
    assert d.downloads.report.filename == "hypoid_report_tp2.01_zeta0.04.html"
    pd.testing.assert_frame_equal(_csv(d.downloads._csv), pd.read_csv(io.StringIO(result.to_csv())))
    assert "mesh_hz" not in _netcdf(d.downloads._netcdf().getvalue()).coords
    assert d.runner.run is run


def test_physical_downloads_are_of_the_run_shown(dashboard):
    """A new run (another load and damping): the files' pair is at its Tp and ζ."""
    d = dashboard
    d.display.units = "physical"
    d.params.param.update(tp=2.81, zeta=0.05)
    result = d.runner.run.result
    assert d.downloads.csv.filename == "hypoid_sweep_tp2.81_zeta0.05_physical.csv"
    pair = PhysicalSystem.table1(zeta=0.05).at_tp(2.81)
    ds = _netcdf(d.downloads._netcdf().getvalue())
    assert ds.attrs["system_json"] == result.to_physical(pair).attrs["system_json"]
    assert ds.attrs["fs_N"] == pytest.approx(result.fs * pair.force_scale, rel=1e-12)
    assert ds.attrs["tp"] == 2.81
