"""Physical units (issue #8): display axes, physical datasets and files, system files, the CLI's
``--units physical [--system FILE]`` and the report in physical units."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import hypoid
from hypoid.cli import main
from hypoid.model.display import DIMENSIONLESS, DisplayUnits, resolve_units, units_of_dataset
from hypoid.model.units import PhysicalSystem
from helpers import assert_self_contained, embedded_json, parse

W = hypoid.frequency_grid(0.85, 1.05, 0.05)
#: Table 1 by hand: m_em = 1 / (0.0391² / 0.002 + 0.168175² / 0.05), omega_n = sqrt(2e8 / m_em)
M_EM = 1.0 / (0.0391**2 / 0.002 + 0.168175**2 / 0.05)
OMEGA_N = math.sqrt(2e8 / M_EM)


@pytest.fixture(scope="module")
def result():
    return hypoid.sweep(hypoid.LoadCase.from_table(2.01), W)


@pytest.fixture(scope="module")
def system():
    return PhysicalSystem.table1().at_tp(2.01)


# -- axes ---------------------------------------------------------------------------------------
def test_dimensionless_labels_are_the_dashboards_and_scale_by_one():
    d = DIMENSIONLESS
    assert [d.frequency.title, d.fd_std.title, d.fd_mean.title, d.displacement.title, d.velocity.title,
            d.time.title] == ["ω/ωn (–)", "Fd STD (–, dimensionless mesh force)",
                              "Fd mean (–, dimensionless mesh force)", "p (half backlash b)", "p′ (b ωn)",
                              "t (1/ωn)"]
    from hypoid.reporting import plots

    assert (plots.W_LABEL, plots.P_LABEL, plots.T_LABEL) == (d.frequency.title, d.displacement.title, d.time.title)
    assert not d.is_physical and d.speed is None
    assert all(getattr(d, a).scale == 1.0 for a in ("frequency", "force", "displacement", "velocity", "time"))


def test_physical_axes_of_the_table1_pair_by_hand(system):
    assert OMEGA_N == pytest.approx(16309.884, abs=1e-3)
    u = DisplayUnits.physical(system)
    assert u.frequency.title == "mesh frequency (Hz)" and u.fd_std.title == "Fd STD (N)"
    assert u.displacement.title == "p (µm, dynamic transmission error)" and u.time.title == "t (ms)"
    assert u.frequency.to_display(1.0) == pytest.approx(OMEGA_N / (2 * math.pi), rel=1e-12)  # 2595.80 Hz
    assert u.speed.to_display(1.0) == pytest.approx(60 * OMEGA_N / (2 * math.pi) / 10, rel=1e-12)  # 15575 rpm
    assert u.speed.to_display(1.0) == pytest.approx(15574.79, abs=0.01)
    assert u.fd_std.scale == u.force.scale == 2e8 * 50e-6 == 10000.0
    assert u.displacement.to_display(1.0) == pytest.approx(50.0)           # p = 1 is b = 50 µm
    assert u.velocity.to_display(1.0) == pytest.approx(50e-6 * OMEGA_N)    # b ωn in m/s
    assert u.time.to_display(2 * math.pi) == pytest.approx(2e3 * math.pi / OMEGA_N)  # one period at w = 1, ms
    assert u.frequency.from_display(u.frequency.to_display(0.93)) == pytest.approx(0.93, rel=1e-14)


def test_resolve_units_names_bad_input(system):
    assert resolve_units(None) is DIMENSIONLESS and resolve_units("dimensionless") is DIMENSIONLESS
    assert resolve_units("physical", tp=1.37).system.tp == pytest.approx(1.37, rel=1e-12)
    assert resolve_units(system).system is system and resolve_units(None, system).is_physical
    with pytest.raises(hypoid.ValidationError) as err:
        resolve_units("imperial")
    assert err.value.field == "units"
    with pytest.raises(hypoid.ValidationError) as err:
        resolve_units("dimensionless", system)
    assert err.value.field == "system"


# -- the system ---------------------------------------------------------------------------------
def test_system_file_round_trip_and_load_case(tmp_path):
    s = PhysicalSystem(ip=0.0015, ig=0.06, lambda_pm=0.04, lambda_gm=0.17, kmm=3e8, backlash=60e-6, torque=1500.0,
                       pinion_teeth=11, zeta=0.05)
    s.to_file(tmp_path / "pair.json")
    back = PhysicalSystem.from_file(tmp_path / "pair.json")
    assert back.to_dict() == s.to_dict() == json.loads((tmp_path / "pair.json").read_text())
    # at_tp: the torque that gives a load
    assert s.at_tp(2.5).tp == pytest.approx(2.5, rel=1e-12) and s.at_tp(2.5).kmm == s.kmm
    # the case of the system: Table 2 harmonics at its Tp, its own eta and zeta
    case = s.load_case()
    assert case.tp == s.tp and case.zeta == 0.05 and case.mesh.eta == s.eta != 0.74
    ref = hypoid.default_table().mesh_at(s.tp)
    assert case.mesh.k.amplitudes == ref.k.amplitudes and case.mesh.e.phases == ref.e.phases
    # with the pair's own eta the model's mean force is the physical one exactly
    assert case.fs * s.force_scale == pytest.approx(s.fs_newton, rel=1e-12)


@pytest.mark.parametrize("doc, field", [
    ({"colour": "red"}, "colour"),
    ({"ip": -0.002}, "ip"),
    ({"kmm": "stiff"}, "kmm"),
    ({"pinion_teeth": 10.5}, "pinion_teeth"),
    ({"backlash": None}, "backlash"),
])
def test_bad_system_fields_are_named(doc, field):
    with pytest.raises(hypoid.ValidationError) as err:
        PhysicalSystem.from_dict({**PhysicalSystem.table1().to_dict(), **doc})
    assert err.value.field == field


def test_bad_system_files_are_named(tmp_path):
    (tmp_path / "a.json").write_text("{not json")
    (tmp_path / "b.json").write_text("[1, 2]")
    partial = PhysicalSystem.table1().to_dict()
    del partial["kmm"]
    (tmp_path / "c.json").write_text(json.dumps(partial))
    for name, field, text in (("a.json", "system", "not valid JSON"), ("b.json", "system", "top level"),
                              ("c.json", "kmm", "missing"), ("none.json", "system", "does not exist")):
        with pytest.raises(hypoid.ValidationError) as err:
            PhysicalSystem.from_file(tmp_path / name)
        assert err.value.field == field and text in str(err.value)
    # zeta may be left out (the paper's 0.04)
    del partial["zeta"]
    partial["kmm"] = 2e8
    assert PhysicalSystem.from_dict(partial).zeta == 0.04


# -- results in physical units ------------------------------------------------------------------
def test_physical_dataset_is_the_model_times_the_scales_exactly(result, system):
    ds = result.to_physical(system)
    k_b = system.kmm * system.backlash
    for v in ("fd_std", "fd_mean", "fd_min", "fd_max", "lfd_mean"):
        np.testing.assert_array_equal(ds[f"{v}_N"].values, ds[v].values * k_b)
        assert ds[f"{v}_N"].attrs["units"] == "N"
    for v in ("p_min", "p_max", "end_p"):
        np.testing.assert_array_equal(ds[f"{v}_um"].values, ds[v].values * (system.backlash * 1e6))
    np.testing.assert_allclose(ds["end_v_m_s"].values, ds["end_v"].values * system.backlash * OMEGA_N, rtol=1e-12)
    np.testing.assert_allclose(ds["mesh_hz"].values, W * OMEGA_N / (2 * math.pi), rtol=1e-12)
    np.testing.assert_allclose(ds["pinion_rpm"].values, ds["mesh_hz"].values * 60 / 10, rtol=1e-12)
    # the model's own variables stay untouched
    xr.testing.assert_identical(ds["fd_std"].drop_vars(["mesh_hz", "pinion_rpm"]), result.dataset["fd_std"])
    assert ds.attrs["units"] == "physical" and ds.attrs["fs_N"] == pytest.approx(result.fs * 1e4)
    assert PhysicalSystem.from_dict(json.loads(ds.attrs["system_json"])).to_dict() == system.to_dict()
    assert result.to_physical().attrs["system_json"] == ds.attrs["system_json"]  # default: Table 1 at this Tp


def test_physical_netcdf_and_json_round_trip(result, system, tmp_path):
    result.save(tmp_path / "s.nc", units=system)
    back = xr.load_dataset(tmp_path / "s.nc")
    xr.testing.assert_identical(back, result.to_physical(system))
    assert units_of_dataset(back).system.to_dict() == system.to_dict()
    again = hypoid.SweepResult.load(tmp_path / "s.nc")  # the model's variables are read back too
    np.testing.assert_array_equal(again.dataset["fd_std"].values, result.dataset["fd_std"].values)
    result.save(tmp_path / "s.json", units=system)
    doc = json.loads((tmp_path / "s.json").read_text())
    np.testing.assert_allclose(doc["coords"]["mesh_hz"]["data"], W * OMEGA_N / (2 * math.pi), rtol=1e-12)
    up = doc["coords"]["direction"]["data"].index("up")
    np.testing.assert_array_equal(doc["data_vars"]["fd_std_N"]["data"][up],
                                  result.branch("up")["fd_std"].values * 1e4)
    xr.testing.assert_identical(hypoid.SweepResult.load(tmp_path / "s.json").dataset, back)  # JSON == netCDF


def test_physical_csv_columns(result, system):
    df = result.to_frame(units=system)
    assert list(df.columns[:14]) == ["direction", "frequency", "mesh_hz", "pinion_rpm", "fd_std_N", "fd_mean_N",
                                     "fd_min_N", "fd_max_N", "p_min_um", "p_max_um", "impact", "period",
                                     "motion", "lyapunov"]
    text = result.to_csv(units=system)
    assert text.splitlines()[0] == ",".join(df.columns[:14])
    plain = result.to_frame()
    np.testing.assert_array_equal(df["fd_std_N"], plain["fd_std"] * 1e4)
    assert list(df["direction"]) == list(plain["direction"]) and list(df["impact"]) == list(plain["impact"])


def test_simulation_in_physical_units(system):
    sim = hypoid.simulate(hypoid.LoadCase.from_table(2.01), 0.95, periods=2)
    df = sim.to_frame(units=system)
    assert list(df.columns) == ["t_ms", "p_um", "dp_m_s", "fd_N"]
    np.testing.assert_allclose(df["t_ms"], sim.t * 1e3 / OMEGA_N, rtol=1e-12)
    np.testing.assert_allclose(df["p_um"], sim.p * 50.0, rtol=1e-12)
    np.testing.assert_allclose(df["fd_N"], sim.fd * 1e4, rtol=1e-12)
    s = sim.summary(units=system)
    assert s["fd_std_N"] == pytest.approx(sim.stats["fd_std"] * 1e4) and s["mesh_hz"] == pytest.approx(
        0.95 * OMEGA_N / (2 * math.pi))


# -- the command line -----------------------------------------------------------------------------
def test_cli_sweep_physical_csv_matches_the_api(tmp_path, capsys):
    out = tmp_path / "x.csv"
    argv = ["sweep", "--load", "2.01", "--w-min", "0.85", "--w-max", "1.05", "--w-step", "0.05"]
    assert main([*argv, "--units", "physical", "--output", str(out)]) == 0
    assert "N (Fs 34974 N; ω/ωn = 1 is 2595.8 Hz, 15575 rpm)" in capsys.readouterr().err
    df = pd.read_csv(out)
    ref = hypoid.sweep(hypoid.LoadCase.from_table(2.01), W).to_frame(units=PhysicalSystem.table1().at_tp(2.01))
    assert list(df.columns) == list(ref.columns[:14])
    np.testing.assert_allclose(df["fd_std_N"], ref["fd_std_N"], rtol=1e-9)
    np.testing.assert_allclose(df["mesh_hz"], ref["mesh_hz"], rtol=1e-9)
    # without --units the same command writes the dimensionless CSV, whose STD is 1/10000 of it
    plain = tmp_path / "plain.csv"
    assert main([*argv, "--output", str(plain)]) == 0
    np.testing.assert_allclose(pd.read_csv(plain)["fd_std"] * 1e4, df["fd_std_N"], rtol=1e-9)


def test_cli_system_file_sets_load_eta_and_zeta(tmp_path, capsys):
    s = PhysicalSystem.table1(torque=1000.0, zeta=0.05)
    s.to_file(tmp_path / "pair.json")
    out = tmp_path / "s.nc"
    assert main(["sweep", "--units", "physical", "--system", str(tmp_path / "pair.json"), "--w-min", "0.9",
                 "--w-max", "1.0", "--w-step", "0.05", "--output", str(out)]) == 0
    ds = xr.load_dataset(out)
    case = hypoid.SweepResult(ds).case
    assert case.tp == pytest.approx(s.tp) and case.zeta == 0.05 and case.mesh.eta == pytest.approx(s.eta)
    assert ds.attrs["fs_N"] == pytest.approx(1000.0 / 0.0391, rel=1e-12)  # Fs = Tp / λpm
    ref = hypoid.sweep(s.load_case(), hypoid.frequency_grid(0.9, 1.0, 0.05))
    np.testing.assert_allclose(ds["fd_std_N"].values, ref.dataset["fd_std"].values * 1e4, rtol=1e-9)
    sim_out = tmp_path / "t.csv"
    assert main(["simulate", "--units", "physical", "--system", str(tmp_path / "pair.json"), "--w", "0.95",
                 "--periods", "2", "--output", str(sim_out)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(pd.read_csv(sim_out).columns) == ["t_ms", "p_um", "dp_m_s", "fd_N"]
    assert summary["fd_std_N"] == pytest.approx(summary["fd_std"] * 1e4)


# -- the report -----------------------------------------------------------------------------------
def test_report_in_physical_units_labels_and_system_table(result, system):
    from hypoid.reporting.case_report import spectrum_figure

    page = hypoid.report(result=result, units="physical", system=system)
    assert_self_contained(page)
    data = embedded_json(page, "hypoid-report")
    assert data["units"] == "physical" and data["system"] == system.to_dict()
    cells = {r[0]: r[1:] for r in parse(page).rows if r}
    assert cells["ωn = √(kmm / mem) (natural frequency)"] == [f"{OMEGA_N:.6g} rad/s"]
    assert cells["Fs = Tp / λpm (mean mesh force)"] == [f"{system.fs_newton:.6g} N"]
    assert cells["ω/ωn = 1: pinion speed"] == [f"{60 * OMEGA_N / (2 * math.pi) / 10:.6g} rpm"]
    assert "kmm = 2e8 N/m" in cells["assumptions (Table 1 pair)"][0]
    for label in ("mesh frequency (Hz)", "Fd STD (N)", "Fd mean (N)", "t (ms)", "pinion speed (rpm)"):
        assert label in page
    # the spectra are the dashboard's figure in physical units: Hz on x, N on y, rpm in the hover
    fig = spectrum_figure(result, None, "fd_std", units=DisplayUnits.physical(system))
    assert (fig.xaxis[0].axis_label, fig.yaxis[0].axis_label) == ("mesh frequency (Hz)", "Fd STD (N)")
    markers = fig.select_one({"name": "markers-fd_std"}).data
    up = np.asarray(markers["branch"]) == "up"
    np.testing.assert_allclose(np.asarray(markers["frequency"])[up], W * OMEGA_N / (2 * math.pi), rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(markers["value"])[up], result.branch("up")["fd_std"].values * 1e4)
    hover = [t for t in fig.tools if type(t).__name__ == "HoverTool"][0]
    assert ("pinion speed (rpm)", "@rpm{0}") in hover.tooltips
    # dimensionless (default) has no system table and the model's labels
    plain = hypoid.report(result=result)
    assert "Physical gear pair" not in plain and embedded_json(plain, "hypoid-report")["system"] is None


def test_cli_report_physical(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "--load", "2.81", "--w-min", "0.9", "--w-max", "1.1", "--w-step", "0.1",
                 "--units", "physical", "--output", str(out)]) == 0
    page = out.read_text(encoding="utf-8")
    assert_self_contained(page)
    data = embedded_json(page, "hypoid-report")
    assert data["units"] == "physical" and data["system"]["torque"] == pytest.approx(
        PhysicalSystem.table1().at_tp(2.81).torque)
    assert "--units physical" in page and "Physical gear pair (SI)" in page
