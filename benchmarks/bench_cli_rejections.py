"""How fast ``hypoid`` rejects bad invocations: every case of tests/test_cli_battery.py, in-process.

Each bad invocation must be refused before any computation starts (argument checks only).  The
battery in the test suite checks *what* is printed; this script measures *how long* it takes:

    python benchmarks/bench_cli_rejections.py [--repeat 3]

Prints the slowest cases and the median/max time per case, and the max as a fraction of the
10 s a user would wait at most (the former test's bound); exits 0 whatever it measures.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from hypoid.cli import main as cli_main  # noqa: E402
from test_cli_battery import CASES, write_scratch  # noqa: E402

BUDGET_S = 10.0


def measure(repeat: int) -> list[tuple[str, float, int]]:
    rows = []
    for ident, argv, _ in CASES:
        best, code = float("inf"), None
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                tmp = Path(write_scratch(Path(tmp)))
                args = [a.replace("{tmp}", str(tmp)) for a in argv]
                sink = io.StringIO()
                t0 = time.perf_counter()
                with contextlib.redirect_stderr(sink), contextlib.redirect_stdout(sink):
                    code = cli_main(args)
                best = min(best, time.perf_counter() - t0)
        rows.append((ident, best, code))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per case (the best is kept)")
    args = ap.parse_args(argv)
    rows = measure(args.repeat)
    times = [t for _, t, _ in rows]
    for ident, t, code in sorted(rows, key=lambda r: -r[1])[:10]:
        print(f"{ident:40s} {t * 1000:8.1f} ms  exit {code}")
    print(f"\n{len(rows)} bad invocations: median {statistics.median(times) * 1000:.1f} ms, "
          f"max {max(times) * 1000:.1f} ms = {max(times) / BUDGET_S:.4f} of the {BUDGET_S:.0f} s budget "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    not_two = [ident for ident, _, code in rows if code != 2]
    if not_two:
        print(f"exit status other than 2: {not_two}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
