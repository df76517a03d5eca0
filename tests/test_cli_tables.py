"""Issue #8 on the command line: ``--table FILE`` (a tooth-contact table instead of Table 2) for
every command that builds a case from a load, and ``hypoid jumps --units physical``.  Bad tables
are in tests/test_cli_battery.py."""
from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.cli import main
from hypoid.model.tables import MeshTable
from hypoid.model.units import PhysicalSystem
from helpers import embedded_json, tca_frame  # Table 2 with another k and eta

W = ["--w-min", "0.8", "--w-max", "1.1", "--w-step", "0.05"]
GRID = hypoid.frequency_grid(0.8, 1.1, 0.05)


@pytest.fixture
def tca(tmp_path):
    path = tmp_path / "tca.csv"
    MeshTable(tca_frame(), source=path.name).write(path)
    return path


def _without_created(ds: xr.Dataset) -> xr.Dataset:
    return ds.assign_attrs(created=None)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_cli_sweep_with_a_table_equals_the_api_exactly(tmp_path, suffix):
    table_path = tmp_path / f"tca{suffix}"
    MeshTable(tca_frame(), source=table_path.name).write(table_path)
    out = tmp_path / "o.nc"
    assert main(["sweep", "--load", "1.7", "--table", str(table_path), "--output", str(out)]) == 0
    got = xr.load_dataset(out)
    ref = hypoid.sweep(hypoid.LoadCase.from_table(1.7, table=MeshTable.read(table_path))).dataset
    xr.testing.assert_identical(_without_created(got), _without_created(ref))
    case = hypoid.SweepResult(got).case
    assert case.mesh.eta == 0.80 and len(case.mesh.k.amplitudes) == 2  # the table's, not Table 2's
    plain = hypoid.sweep(hypoid.LoadCase.from_table(1.7)).dataset
    assert not np.array_equal(plain["fd_std"].values, got["fd_std"].values)


def test_table_with_system_takes_tp_eta_zeta_from_the_system(tmp_path, tca):
    s = PhysicalSystem.table1(torque=1000.0, zeta=0.05)
    s.to_file(tmp_path / "pair.json")
    out = tmp_path / "s.nc"
    assert main(["sweep", "--units", "physical", "--system", str(tmp_path / "pair.json"), "--table", str(tca),
                 *W, "--output", str(out)]) == 0
    got = hypoid.SweepResult(xr.load_dataset(out))
    ref = hypoid.sweep(s.load_case(table=MeshTable.read(tca)), GRID)
    assert got.case.tp == pytest.approx(s.tp) and got.case.zeta == 0.05
    assert got.case.mesh.eta == pytest.approx(s.eta)  # the pair's eta, not the table's 0.80
    assert got.case.mesh.k.to_dict() == ref.case.mesh.k.to_dict()  # the table's harmonics
    np.testing.assert_array_equal(got.dataset["fd_std"].values, ref.dataset["fd_std"].values)


def test_simulate_and_branches_use_the_table(tmp_path, tca, capsys):
    case = hypoid.LoadCase.from_table(2.01, table=MeshTable.read(tca))
    assert main(["simulate", "--load", "2.01", "--table", str(tca), "--w", "0.95", "--periods", "2",
                 "--output", str(tmp_path / "t.csv")]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["fd_std"] == hypoid.simulate(case, 0.95, periods=2).stats["fd_std"]
    out = tmp_path / "b.json"
    assert main(["branches", "--load", "2.01", "--table", str(tca), "--w-min", "1.3", "--w-max", "1.4",
                 "--max-period", "1", "--output", str(out)]) == 0
    ref = hypoid.compute_branches(case, 1.3, 1.4, max_period=1)
    got = json.loads(out.read_text())
    assert got == json.loads(json.dumps(ref.to_dict()))


def test_report_names_the_table(tmp_path, tca):
    out = tmp_path / "r.html"
    assert main(["report", "--load", "2.01", "--table", str(tca), *W, "--output", str(out)]) == 0
    data = embedded_json(out.read_text(encoding="utf-8"), "hypoid-report")
    table = MeshTable.read(tca)
    assert data["mesh_table"] == table.describe() and table.digest[:12] in data["mesh_table"]
    assert data["case"] == hypoid.LoadCase.from_table(2.01, table=table).to_dict()
    assert "--table" in out.read_text(encoding="utf-8")  # the command line in the provenance
    # without --table the report says it was Table 2
    assert main(["report", "--load", "2.01", *W, "--output", str(out)]) == 0
    assert embedded_json(out.read_text(encoding="utf-8"), "hypoid-report")["mesh_table"].startswith("table2.csv")


def test_map_and_study_use_the_table(tmp_path, tca):
    table = MeshTable.read(tca)
    out = tmp_path / "m.nc"
    assert main(["map", "--tp", "1.5:2.5:2", "--table", str(tca), *W, "--no-refine", "--output", str(out)]) == 0
    ds = xr.load_dataset(out)
    assert ds.attrs["mesh_table"] == table.describe()
    ref = hypoid.analysis.boundary_map.boundary_map([1.5, 2.5], [0.04], GRID, refine=False, table=table)
    np.testing.assert_array_equal(ds["max_std"].values, ref["max_std"].values)
    # a study: --table, or the config's table (a path relative to the config file), same study
    (tmp_path / "study.toml").write_text('task = "jumps"\ntable = "tca.csv"\n[case]\ntp = 2.01\n'
                                         '[frequencies]\nw_min = 0.8\nw_max = 1.1\nw_step = 0.05\n'
                                         '[jumps]\nrefine = false\n[grid]\nzeta = [0.04, 0.06]\n')
    from hypoid.studies.config import load_config, study_from_config

    study = study_from_config(load_config(tmp_path / "study.toml"), base_dir=tmp_path)
    assert study.case({}).to_dict() == hypoid.LoadCase.from_table(2.01, table=table).to_dict()
    rebuilt = study_from_config(json.loads(json.dumps(study.to_config())))  # the table travels inline
    assert rebuilt.table == table and rebuilt.fingerprint() == study.fingerprint()
    assert study.fingerprint() != study_from_config(
        {k: v for k, v in study.to_config().items() if k != "table"}).fingerprint()
    sout = tmp_path / "s.nc"
    assert main(["study", "--config", str(tmp_path / "study.toml"), "--workers", "1", "--output", str(sout)]) == 0
    expected = hypoid.find_jumps(hypoid.sweep(hypoid.LoadCase.from_table(2.01, table=table), GRID), refine=False)
    assert float(xr.load_dataset(sout)["max_std"].sel(zeta=0.04)) == expected.max_std


def test_jumps_in_physical_units_match_the_api(tmp_path, capsys):
    out = tmp_path / "j.json"
    argv = ["jumps", "--load", "2.01", "--w-min", "0.8", "--w-max", "1.1", "--w-step", "0.01"]
    assert main([*argv, "--units", "physical", "--output", str(out)]) == 0
    got = json.loads(out.read_text())
    system = PhysicalSystem.table1().at_tp(2.01)
    ref = hypoid.find_jumps(hypoid.sweep(hypoid.LoadCase.from_table(2.01), hypoid.frequency_grid(0.8, 1.1, 0.01)))
    plain = json.loads(json.dumps(ref.to_dict()))
    # the dimensionless schema unchanged, the physical values beside it
    assert {k: got[k] for k in plain if k != "jumps"} == {k: v for k, v in plain.items() if k != "jumps"}
    assert [{k: j[k] for k in pj} for j, pj in zip(got["jumps"], plain["jumps"])] == plain["jumps"]
    assert got["units"] == "physical" and got["system"] == system.to_dict()
    hz = system.omega_n / (2 * np.pi)
    assert got["fs_N"] == pytest.approx(ref.fs * system.force_scale, rel=1e-12)
    assert got["max_std_N"] == pytest.approx(ref.max_std * 1e4, rel=1e-12)
    assert got["jumps"] and len(got["jumps"]) == len(ref.jumps)
    for j, r in zip(got["jumps"], ref.jumps):
        assert j["w_located_hz"] == pytest.approx(r.w_located * hz, rel=1e-12)
        assert j["w_located_rpm"] == pytest.approx(r.w_located * hz * 60 / 10, rel=1e-12)
        assert j["std_after_N"] == pytest.approx(r.std_after * 1e4, rel=1e-12)
    np.testing.assert_allclose(got["hysteresis_hz"], np.asarray(ref.hysteresis) * hz, rtol=1e-12)
    assert " Hz)" in capsys.readouterr().err
    # and the API gives the same dict
    from hypoid.model.display import resolve_units

    assert got == json.loads(json.dumps(ref.to_dict(resolve_units("physical", tp=2.01))))
