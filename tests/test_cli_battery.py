"""A battery of bad invocations across every ``hypoid`` command: each exits with status 2 and
exactly one line on stderr naming the problem, never a traceback, and writes no output file.

Run in-process through :func:`hypoid.cli.main`, plus a few through the installed ``hypoid``
console script.  How fast each case is rejected (milliseconds: before any sweep starts) is
measured by ``benchmarks/bench_cli_rejections.py``, not asserted here.
"""
from __future__ import annotations

import argparse
import importlib
import json
import socket
import subprocess

import pytest

from hypoid.cli import main
from hypoid.cli.main import COMMAND_MODULES, build_parser
from hypoid.model.units import PhysicalSystem
from hypoid.studies.config import MAX_CONFIG_BYTES

GOOD_CONVERT = ["--ip", "0.001", "--ig", "0.005", "--lambda-pm", "0.03", "--lambda-gm", "0.09",
                "--kmm", "3e8", "--backlash", "5e-5", "--torque", "100", "--pinion-teeth", "11"]
GOOD_STUDY = """task = "sweep"
[case]
tp = 2.01
[frequencies]
w_min = 0.9
w_max = 1.1
w_step = 0.1
[grid]
zeta = [0.03, 0.04]
"""

#: (id, argv with {tmp} for the scratch directory, text the one line must contain)
CASES = [
    # -- top level
    ("no-command", [], "command is required"),
    ("unknown-command", ["frobnicate"], "invalid choice"),
    ("unknown-option", ["--bogus"], "unrecognized"),
    # -- sweep
    ("sweep-missing-required", ["sweep"], "required"),
    ("sweep-nan-load", ["sweep", "--load", "nan", "-o", "{tmp}/s.csv"], "finite"),
    ("sweep-load-outside-table", ["sweep", "--load", "9", "-o", "{tmp}/s.csv"], "load range"),
    ("sweep-zero-damping", ["sweep", "--load", "2.01", "--zeta", "0", "-o", "{tmp}/s.csv"], "zeta"),
    ("sweep-negative-damping", ["sweep", "--load", "2.01", "--zeta", "-0.1", "-o", "{tmp}/s.csv"], "zeta"),
    ("sweep-reversed-range", ["sweep", "--load", "2.01", "--w-min", "2", "--w-max", "1", "-o", "{tmp}/s.csv"],
     "w_max"),
    ("sweep-zero-step", ["sweep", "--load", "2.01", "--w-step", "0", "-o", "{tmp}/s.csv"], "w_step"),
    ("sweep-absurd-step-count", ["sweep", "--load", "2.01", "--w-min", "0.1", "--w-max", "100",
                                 "--w-step", "1e-6", "-o", "{tmp}/s.csv"], "frequencies requested"),
    ("sweep-zero-frequency", ["sweep", "--load", "2.01", "--w-min", "0", "-o", "{tmp}/s.csv"], "w_min"),
    ("sweep-unknown-file-type", ["sweep", "--load", "2.01", "-o", "{tmp}/s.xlsx"], "--output"),
    ("sweep-missing-directory", ["sweep", "--load", "2.01", "-o", "{tmp}/no/such/dir/s.csv"], "directory"),
    ("sweep-unknown-method", ["sweep", "--load", "2.01", "--method", "euler", "-o", "{tmp}/s.csv"], "method"),
    ("sweep-too-few-steps", ["sweep", "--load", "2.01", "--steps-per-period", "3", "-o", "{tmp}/s.csv"],
     "steps_per_period"),
    ("sweep-progress-and-no-progress", ["sweep", "--load", "2.01", "--progress", "--no-progress",
                                        "-o", "{tmp}/s.csv"], "not allowed with"),
    ("sweep-bad-max-periods", ["sweep", "--load", "2.01", "--max-periods", "abc", "-o", "{tmp}/s.csv"],
     "--max-periods"),
    ("sweep-bad-phase", ["sweep", "--load", "2.01", "--phi-k", "zz", "-o", "{tmp}/s.csv"], "phase"),
    ("sweep-infinite-amplitude", ["sweep", "--load", "2.01", "--ka", "inf", "-o", "{tmp}/s.csv"], "finite"),
    ("sweep-negative-amplitude", ["sweep", "--load", "2.01", "--ea", "-1", "-o", "{tmp}/s.csv"], "e.amplitudes[0]"),
    # -- simulate
    ("simulate-zero-w", ["simulate", "--load", "2.01", "--w", "0", "-o", "{tmp}/t.csv"], "w: 0.0 is outside"),
    ("simulate-negative-w", ["simulate", "--load", "2.01", "--w", "-1", "-o", "{tmp}/t.csv"], "w: -1.0 is outside"),
    ("simulate-zero-periods", ["simulate", "--load", "2.01", "--w", "1", "--periods", "0", "-o", "{tmp}/t.csv"],
     "periods"),
    ("simulate-absurd-periods", ["simulate", "--load", "2.01", "--w", "1", "--periods", "100000000",
                                 "-o", "{tmp}/t.csv"], "periods"),
    # -- jumps
    ("jumps-zero-tol", ["jumps", "--load", "2.01", "--tol", "0", "-o", "{tmp}/j.json"], "--tol"),
    ("jumps-wrong-suffix", ["jumps", "--load", "2.01", "-o", "{tmp}/j.csv"], "--output"),
    ("jumps-reversed-range", ["jumps", "--load", "2.01", "--w-min", "3", "--w-max", "1", "-o", "{tmp}/j.json"],
     "w_max"),
    # -- map
    ("map-bad-grid", ["map", "--tp", "1:2", "-o", "{tmp}/m.nc"], "--tp"),
    ("map-empty-grid", ["map", "--tp", "1:2:0", "-o", "{tmp}/m.nc"], "--tp"),
    ("map-regime-two-zetas", ["map", "--tp", "1:3:3", "--zeta", "0.01:0.1:3", "--regime", "-o", "{tmp}/m.nc"],
     "one damping ratio"),
    ("map-zero-workers", ["map", "--tp", "1:3:3", "--workers", "0", "-o", "{tmp}/m.nc"], "--workers"),
    ("map-negative-tp-star-tol", ["map", "--tp", "1:3:3", "--tp-star-tol", "-1", "-o", "{tmp}/m.nc"],
     "--tp-star-tol"),
    # -- branches
    ("branches-reversed-range", ["branches", "--load", "2.01", "--w-min", "1.2", "--w-max", "1.0",
                                 "-o", "{tmp}/b.json"], "--w-min"),
    ("branches-period-too-long", ["branches", "--load", "2.01", "--w-min", "0.9", "--w-max", "1.1",
                                  "--max-period", "9", "-o", "{tmp}/b.json"], "--max-period"),
    ("branches-wrong-suffix", ["branches", "--load", "2.01", "--w-min", "0.9", "--w-max", "1.1",
                               "-o", "{tmp}/b.csv"], "--output"),
    ("branches-huge-seed-step", ["branches", "--load", "2.01", "--w-min", "0.9", "--w-max", "1.1",
                                 "--seed-step", "5", "-o", "{tmp}/b.json"], "--seed-step"),
    # -- report
    ("report-no-load", ["report", "-o", "{tmp}/r.html"], "--load"),
    ("report-paper-and-load", ["report", "--paper", "--load", "2.01", "-o", "{tmp}/r.html"], "--paper"),
    ("report-wrong-suffix", ["report", "--load", "2.01", "-o", "{tmp}/r.pdf"], "html"),
    # -- convert
    ("convert-missing-options", ["convert"], "required"),
    ("convert-negative-inertia", ["convert", *GOOD_CONVERT, "--ip", "-0.001"], "ip: -0.001"),
    ("convert-zero-teeth", ["convert", *GOOD_CONVERT, "--pinion-teeth", "0"], "teeth"),
    ("convert-nan-stiffness", ["convert", *GOOD_CONVERT, "--kmm", "nan"], "finite"),
    # -- physical units (--units physical [--system FILE.json])
    ("sweep-unknown-units", ["sweep", "--load", "2.01", "--units", "imperial", "-o", "{tmp}/s.csv"], "--units"),
    ("sweep-system-without-physical", ["sweep", "--system", "{tmp}/pair.json", "-o", "{tmp}/s.csv"],
     "--system needs --units physical"),
    ("sweep-system-bad-json", ["sweep", "--units", "physical", "--system", "{tmp}/malformed.json",
                               "-o", "{tmp}/s.csv"], "not valid JSON"),
    ("sweep-system-unknown-key", ["sweep", "--units", "physical", "--system", "{tmp}/unknown_key.json",
                                  "-o", "{tmp}/s.csv"], "colour: unknown field"),
    ("sweep-system-negative-inertia", ["sweep", "--units", "physical", "--system", "{tmp}/negative.json",
                                       "-o", "{tmp}/s.csv"], "ip: -0.002"),
    ("sweep-system-missing-file", ["sweep", "--units", "physical", "--system", "{tmp}/none.json",
                                   "-o", "{tmp}/s.csv"], "does not exist"),
    ("sweep-system-and-load", ["sweep", "--units", "physical", "--system", "{tmp}/pair.json", "--load", "2.01",
                               "-o", "{tmp}/s.csv"], "--load conflicts with --system"),
    ("sweep-physical-without-load", ["sweep", "--units", "physical", "-o", "{tmp}/s.csv"], "--load is required"),
    ("simulate-system-and-zeta", ["simulate", "--units", "physical", "--system", "{tmp}/pair.json", "--zeta",
                                  "0.05", "--w", "1", "-o", "{tmp}/t.csv"], "--zeta conflicts with --system"),
    ("simulate-system-load-off-table", ["simulate", "--units", "physical", "--system", "{tmp}/light.json",
                                        "--w", "1", "-o", "{tmp}/t.csv"], "load range"),
    ("report-system-and-eta", ["report", "--units", "physical", "--system", "{tmp}/pair.json", "--eta", "0.8",
                               "-o", "{tmp}/r.html"], "--eta conflicts with --system"),
    ("report-paper-physical", ["report", "--paper", "--units", "physical", "-o", "{tmp}/r.html"], "--paper"),
    # -- tooth-contact tables (--table FILE.csv|json): the file, row and column named
    ("sweep-table-bad-cell", ["sweep", "--load", "2.01", "--table", "{tmp}/bad_cell.csv", "-o", "{tmp}/s.csv"],
     "bad_cell.csv: row 2, column 'k_a1': not a number"),
    ("sweep-table-missing-file", ["sweep", "--load", "2.01", "--table", "{tmp}/none.csv", "-o", "{tmp}/s.csv"],
     "cannot read mesh table"),
    ("simulate-table-unknown-column", ["simulate", "--load", "1.5", "--table", "{tmp}/bad_column.csv", "--w", "1",
                                       "-o", "{tmp}/t.csv"], "column 'k_b1': unknown column"),
    ("jumps-table-negative-amplitude", ["jumps", "--load", "1.5", "--table", "{tmp}/negative_amp.json",
                                        "-o", "{tmp}/j.json"], "negative_amp.json: row 1, column 'e_a1'"),
    ("jumps-table-malformed-json", ["jumps", "--load", "1.5", "--table", "{tmp}/malformed_table.json",
                                    "-o", "{tmp}/j.json"], "cannot read mesh table"),
    ("branches-table-load-outside", ["branches", "--load", "2.5", "--table", "{tmp}/tca.csv", "--w-min", "0.9",
                                     "--w-max", "1.1", "-o", "{tmp}/b.json"], "load range [1.0, 2.0]"),
    ("report-table-unsorted-loads", ["report", "--load", "1.5", "--table", "{tmp}/unsorted.csv",
                                     "-o", "{tmp}/r.html"], "row 2, column 'tp'"),
    ("report-paper-table", ["report", "--paper", "--table", "{tmp}/tca.csv", "-o", "{tmp}/r.html"], "--table"),
    ("map-table-bad-cell", ["map", "--tp", "1:2:2", "--table", "{tmp}/bad_cell.csv", "-o", "{tmp}/m.nc"],
     "row 2, column 'k_a1'"),
    ("sweep-system-load-outside-table", ["sweep", "--units", "physical", "--system", "{tmp}/pair.json", "--table",
                                         "{tmp}/tca.csv", "-o", "{tmp}/s.csv"], "load range [1.0, 2.0]"),
    ("study-table-bad-cell", ["study", "--config", "{tmp}/good.toml", "--table", "{tmp}/bad_cell.csv",
                              "-o", "{tmp}/s.nc"], "row 2, column 'k_a1'"),
    # -- jumps in physical units
    ("jumps-system-without-physical", ["jumps", "--system", "{tmp}/pair.json", "-o", "{tmp}/j.json"],
     "--system needs --units physical"),
    ("jumps-physical-without-load", ["jumps", "--units", "physical", "-o", "{tmp}/j.json"], "--load is required"),
    # -- study (config files)
    ("study-missing-config", ["study", "--config", "{tmp}/none.toml", "-o", "{tmp}/s.nc"], "does not exist"),
    ("study-malformed-config", ["study", "--config", "{tmp}/malformed.toml", "-o", "{tmp}/s.nc"], "not valid TOML"),
    ("study-huge-config", ["study", "--config", "{tmp}/huge.toml", "-o", "{tmp}/s.nc"], "bytes"),
    ("study-binary-config", ["study", "--config", "{tmp}/binary.json", "-o", "{tmp}/s.nc"], "UTF-8"),
    ("study-wrong-config-type", ["study", "--config", "{tmp}/study.yaml", "-o", "{tmp}/s.nc"], ".toml"),
    ("study-bad-grid", ["study", "--config", "{tmp}/badgrid.toml", "-o", "{tmp}/s.nc"], "grid"),
    ("study-wrong-output", ["study", "--config", "{tmp}/good.toml", "-o", "{tmp}/s.csv"], "--output"),
    ("study-zero-workers", ["study", "--config", "{tmp}/good.toml", "-o", "{tmp}/s.nc", "--workers", "0"],
     "--workers"),
    # -- boundary (exact curves)
    ("boundary-zeta-out-of-range", ["boundary", "--zeta", "2", "--output", "{tmp}/b.json"], "zeta"),
    ("boundary-zeta-not-a-grid", ["boundary", "--zeta", "0.01:x:3", "--output", "{tmp}/b.json"], "zeta"),
    ("boundary-wrong-output", ["boundary", "--zeta", "0.04", "--output", "{tmp}/b.csv"], "--output"),
    ("boundary-zeta-without-load", ["boundary", "--parameter", "zeta", "--output", "{tmp}/b.json"], "--load"),
    ("boundary-reversed-range", ["boundary", "--zeta", "0.04", "--w-min", "2", "--w-max", "1",
                                 "--output", "{tmp}/b.json"], "--w-min"),
    ("study-scheduler-without-dask", ["study", "--config", "{tmp}/good.toml", "-o", "{tmp}/s.nc",
                                      "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    # -- basins
    ("basins-grid-too-small", ["basins", "--load", "0.99", "--w", "1.84", "--grid", "1", "--output", "{tmp}/b.nc"],
     "--grid"),
    ("basins-wrong-output", ["basins", "--load", "0.99", "--w", "1.84", "--output", "{tmp}/b.csv"], "--output"),
    ("basins-reversed-range", ["basins", "--load", "0.99", "--w", "1.84", "--v-range", "3", "-3",
                               "--output", "{tmp}/b.nc"], "--v-range"),
    ("basins-without-w", ["basins", "--load", "0.99", "--output", "{tmp}/b.nc"], "--w"),
    ("basins-zero-workers", ["basins", "--load", "0.99", "--w", "1.84", "--workers", "0", "--output", "{tmp}/b.nc"],
     "--workers"),
    # -- serve (all rejected before anything listens)
    ("serve-bad-port", ["serve", "--port", "abc"], "--port"),
    ("serve-port-out-of-range", ["serve", "--port", "70000"], "outside"),
    ("serve-public-without-origin", ["serve", "--address", "0.0.0.0"], "--allow-websocket-origin"),
    ("serve-bad-origin", ["serve", "--allow-websocket-origin", "bad origin"], "origin"),
    ("serve-bad-address", ["serve", "--address", "a b"], "--address"),
    ("serve-zero-max-work", ["serve", "--max-work", "0"], "--max-work"),
    ("serve-text-max-work", ["serve", "--max-work", "lots"], "--max-work"),
    ("serve-tiny-session-check", ["serve", "--check-unused-sessions", "5"], "--check-unused-sessions"),
    ("serve-bad-session-lifetime", ["serve", "--unused-session-lifetime", "soon"], "--unused-session-lifetime"),
    ("serve-text-max-message-size", ["serve", "--max-message-size", "lots"], "--max-message-size"),
    ("serve-bad-scheduler", ["serve", "--scheduler", "host:8786"], "--scheduler"),
    ("serve-tiny-max-message-size", ["serve", "--max-message-size", "1MB"], "--max-message-size"),
]


def write_scratch(tmp_path):
    """The input files the cases name ({tmp}/...), written into ``tmp_path``."""
    (tmp_path / "malformed.toml").write_text('task = "sweep"\n[case\ntp = 2.01\n')
    (tmp_path / "huge.toml").write_text("# padding\n" * (MAX_CONFIG_BYTES // 10 + 10))
    (tmp_path / "binary.json").write_bytes(b"\xff\xfe\x00garbage\x80")
    (tmp_path / "study.yaml").write_text("task: sweep\n")
    (tmp_path / "good.toml").write_text(GOOD_STUDY)
    pair = PhysicalSystem.table1().to_dict()
    (tmp_path / "pair.json").write_text(json.dumps(pair))
    (tmp_path / "light.json").write_text(json.dumps({**pair, "torque": 10.0}))  # Tp 0.015: below Table 2
    (tmp_path / "malformed.json").write_text('{"ip": 0.002,')
    (tmp_path / "unknown_key.json").write_text(json.dumps({**pair, "colour": "red"}))
    (tmp_path / "negative.json").write_text(json.dumps({**pair, "ip": -0.002}))
    table = "tp,eta,k_a1,k_phase1_pi\n1,0.7,0.1,0\n2,0.7,0.05,0\n"  # loads 1..2 only
    (tmp_path / "tca.csv").write_text(table)
    (tmp_path / "bad_cell.csv").write_text(table.replace("0.05", "abc"))
    (tmp_path / "bad_column.csv").write_text(table.replace("k_a1", "k_b1"))
    (tmp_path / "unsorted.csv").write_text("tp,eta,k_a1,k_phase1_pi\n2,0.7,0.1,0\n1,0.7,0.05,0\n")
    (tmp_path / "negative_amp.json").write_text(json.dumps([{"tp": 1, "eta": 0.7, "e_a1": -0.4, "e_phase1_pi": 0},
                                                            {"tp": 2, "eta": 0.7, "e_a1": 0.4, "e_phase1_pi": 0}]))
    (tmp_path / "malformed_table.json").write_text('[{"tp": 1,')
    (tmp_path / "badgrid.toml").write_text(GOOD_STUDY.replace("zeta = [0.03, 0.04]", "zeta = {lo = 0.1, hi = 0.05, n = 3}"))
    return tmp_path


@pytest.fixture
def scratch(tmp_path):
    return write_scratch(tmp_path)


def _argv(argv, tmp):
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def _check_one_line(code, out, err, needle):
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err + out
    assert needle.lower() in lines[0].lower(), lines[0]


def _subcommands(parser) -> dict:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_battery_covers_every_subcommand_that_build_parser_registers():
    """Every subcommand of the real parser has bad invocations here, and every command module of
    the CLI did register (build_parser skips a module that is not shipped: none may be missing)."""
    commands = _subcommands(build_parser())
    registered = set()
    for name in COMMAND_MODULES:
        fresh = argparse.ArgumentParser()
        importlib.import_module(name).register(fresh.add_subparsers(dest="command"))
        registered |= set(_subcommands(fresh))
    assert set(commands) == registered and len(registered) >= len(COMMAND_MODULES)
    covered = {c[1][0] for c in CASES if c[1] and c[1][0] in commands}
    assert set(commands) - covered == set(), f"no bad invocation of {sorted(set(commands) - covered)}"
    # the cases that name no command are the top-level ones, and name no real command either
    others = [c for c in CASES if not c[1] or c[1][0] not in commands]
    assert {c[0] for c in others} == {"no-command", "unknown-command", "unknown-option"}


@pytest.mark.parametrize("argv,needle", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_invocation_exits_2_with_one_line(argv, needle, scratch, capsys):
    before = sorted(p.name for p in scratch.iterdir())
    code = main(_argv(argv, scratch))
    out, err = capsys.readouterr()
    _check_one_line(code, out, err, needle)
    assert sorted(p.name for p in scratch.iterdir()) == before  # nothing written


def test_bad_max_work_in_the_environment_is_one_line(monkeypatch, capsys):
    from hypoid.components import compute

    monkeypatch.setenv("HYPOID_MAX_WORK", "plenty")
    assert compute.MAX_WORK is None  # no earlier in-process invocation left a limit behind
    assert main(["serve"]) == 2
    out, err = capsys.readouterr()
    _check_one_line(2, out, err, "HYPOID_MAX_WORK")


@pytest.mark.parametrize("argv,needle", [
    (["sweep", "--load", "2.01", "--zeta", "0", "-o", "-"], "zeta"),
    (["simulate", "--load", "2.01", "--w", "-1", "-o", "-"], "w: -1.0"),
    (["map", "--tp", "1:2", "-o", "m.nc"], "--tp"),
    (["serve", "--address", "0.0.0.0"], "--allow-websocket-origin"),
], ids=["sweep", "simulate", "map", "serve-public"])
def test_console_script_bad_invocations(argv, needle, tmp_path):
    r = subprocess.run(["hypoid", *argv], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    _check_one_line(r.returncode, r.stdout, r.stderr, needle)
    assert list(tmp_path.iterdir()) == []


def test_console_script_serve_on_a_port_in_use(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run(["hypoid", "serve", "--port", str(port)], capture_output=True, text=True,
                           timeout=120, cwd=tmp_path)
    _check_one_line(r.returncode, r.stdout, r.stderr, "cannot listen")
