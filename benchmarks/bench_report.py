"""Wall time of the paper reproduction page (``hypoid report --paper``): compute and render.

    python benchmarks/bench_report.py [--output paper.html]

Runs :func:`hypoid.reporting.paper.reproduce` (both studies on the paper's grid, jumps located)
and renders the page, then prints the compute and render seconds, the page size, and the total
as a fraction of the 60 s the test suite once asserted; exits 0 whatever it measures.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hypoid.reporting.paper import reproduce  # noqa: E402
from hypoid.reporting.paper_page import render  # noqa: E402

BUDGET_S = 60.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--output", metavar="FILE.html", help="keep the page (default: a temporary file)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.output or Path(tmp) / "paper.html")
        t0 = time.perf_counter()
        rep = reproduce()
        t1 = time.perf_counter()
        page = render(rep, path=path)
        t2 = time.perf_counter()
    total = t2 - t0
    print(f"reproduce {t1 - t0:.1f} s (its own count {rep.seconds:.1f} s), render {t2 - t1:.1f} s, "
          f"page {len(page.encode('utf-8')) / 1e6:.2f} MB")
    print(f"total {total:.1f} s = {total / BUDGET_S:.2f} of the {BUDGET_S:.0f} s budget "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
