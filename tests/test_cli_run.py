"""``hypoid sweep`` / ``hypoid simulate`` through the installed console script and main()."""
from __future__ import annotations

import io
import json
import subprocess

import pandas as pd
import pytest
import xarray as xr

from hypoid.cli import main


def run(*args):
    return subprocess.run(["hypoid", *args], capture_output=True, text=True, timeout=300)


def test_sweep_to_csv_on_stdout_via_console_script():
    p = run("sweep", "--load", "2.01", "--w-min", "0.9", "--w-max", "1.1", "--w-step", "0.05", "--output", "-")
    assert p.returncode == 0, p.stderr
    df = pd.read_csv(io.StringIO(p.stdout))
    assert list(df.columns) == ["direction", "frequency", "fd_std", "fd_mean", "fd_min", "fd_max", "p_min",
                                "p_max", "impact", "period", "motion", "lyapunov"]
    up = df[df.direction == "up"].set_index("frequency")["impact"].to_dict()
    down = df[df.direction == "down"].set_index("frequency")["impact"].to_dict()
    assert up == {0.9: "N1", 0.95: "D", 1.0: "S1", 1.05: "S1", 1.1: "N1"}
    assert list(df[df.direction == "down"].frequency) == [1.1, 1.05, 1.0, 0.95, 0.9]
    assert down[0.9] == "D"


@pytest.mark.parametrize("suffix", [".nc", ".json"])
def test_sweep_writes_netcdf_and_json(tmp_path, suffix):
    out = tmp_path / f"s{suffix}"
    assert main(["sweep", "--load", "2.81", "--w-min", "1", "--w-max", "1", "--direction", "up",
                 "--ka", "0.05", "--phi-k", "-0.9pi", "--output", str(out)]) == 0
    if suffix == ".nc":
        ds = xr.load_dataset(out)
        assert ds.sizes["frequency"] == 1 and list(ds.direction.values) == ["up"]
        case = json.loads(ds.attrs["case_json"])
    else:
        doc = json.loads(out.read_text())  # xarray's dict form
        assert doc["coords"]["frequency"]["data"] == [1.0] and doc["coords"]["direction"]["data"] == ["up"]
        case = json.loads(doc["attrs"]["case_json"])
    assert case["mesh"]["k"]["amplitudes"] == [0.05]
    assert case["mesh"]["k"]["phases"][0] == pytest.approx(-0.9 * 3.141592653589793)


def test_simulate_writes_time_history_and_prints_json(tmp_path):
    out = tmp_path / "sim.csv"
    p = run("simulate", "--load", "2.01", "--w", "0.95", "--from", "1.1", "--periods", "3", "--output", str(out))
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout.strip().splitlines()[-1])
    assert info["impact"] == "D" and info["period"] == 1 and info["fd_std"] > 3
    df = pd.read_csv(out)
    assert list(df.columns) == ["t", "p", "dp", "fd"] and len(df) == 3 * 512 + 1  # w < 1: 2 x 256 steps per period
    assert df.p.min() < -1 < 1 < df.p.max()


def test_dopri5_method_from_the_command_line(tmp_path):
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--load", "2.01", "--w", "1.0", "--method", "dopri5", "--output", str(out)]) == 0
    assert len(pd.read_csv(out)) == 8 * 256 + 1


BAD = [
    ["sweep", "--load", "5", "-o", "x.csv"],
    ["sweep", "--load", "abc", "-o", "x.csv"],
    ["sweep", "--load", "2", "--zeta", "-1", "-o", "x.csv"],
    ["sweep", "--load", "2", "--zeta", "nan", "-o", "x.csv"],
    ["sweep", "--load", "2", "--w-min", "2", "--w-max", "1", "-o", "x.csv"],
    ["sweep", "--load", "2", "--w-min", "0", "-o", "x.csv"],
    ["sweep", "--load", "2", "--w-step", "0", "-o", "x.csv"],
    ["sweep", "--load", "2", "-o", "x.txt"],
    ["sweep", "--load", "2", "-o", "/no/such/dir/x.csv"],
    ["sweep", "--load", "2", "--steps-per-period", "3", "-o", "x.csv"],
    ["sweep", "--load", "2", "--method", "euler", "-o", "x.csv"],
    ["sweep", "--load", "2", "--ka", "1.5", "-o", "x.csv"],
    ["sweep", "--load", "2", "--phi-k", "0.3pix", "-o", "x.csv"],
    ["sweep", "-o", "x.csv"],
    ["simulate", "--load", "2", "--w", "-1", "-o", "x.csv"],
    ["simulate", "--load", "2", "--w", "1", "--periods", "0", "-o", "x.csv"],
    ["simulate", "--load", "2", "--w", "1", "-o", "x.nc"],
    ["bogus"],
    [],
]


@pytest.mark.parametrize("argv", BAD, ids=[" ".join(a) or "<none>" for a in BAD])
def test_bad_input_exits_2_with_one_line(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error:") and "Traceback" not in err


def test_console_script_bad_input_has_no_traceback():
    p = run("sweep", "--load", "9", "-o", "-")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
