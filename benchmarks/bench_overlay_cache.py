"""The periodic-orbit overlay from the cache: how long switching it back on takes.

A :class:`~hypoid.components.dashboard.Dashboard` (no server) at Tp 2.01 over w = 0.8..1.1
computes the branches once (shooting + continuation), then the toggle goes off and on again
``--repeat`` times; the second time the branches come from ``pn.cache``.

    python benchmarks/bench_overlay_cache.py [--repeat 20]

Prints the first computation, the median and max cached re-enable (toggle to overlay redrawn),
and their ratio; the cached path should cost well under 0.3 s (the bound the test suite once
asserted).  Exits 0 whatever it measures.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hypoid.components.dashboard import Dashboard  # noqa: E402
from hypoid.components.parameters import SweepParameters  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    dash = Dashboard(params=SweepParameters(w_min=0.8, w_max=1.1), sync_url=False)
    orbits = dash.spectra.orbits
    t0 = time.perf_counter()
    orbits.enabled = True
    first = time.perf_counter() - t0
    bs = orbits.branches
    cached = []
    for _ in range(args.repeat):
        orbits.enabled = False
        t0 = time.perf_counter()
        orbits.enabled = True
        cached.append(time.perf_counter() - t0)
        assert orbits.branches is bs
    med = statistics.median(cached)
    print(f"first computation {first:.2f} s; cached re-enable over {len(cached)} toggles: median "
          f"{med * 1000:.1f} ms, max {max(cached) * 1000:.1f} ms; first / cached = {first / med:.0f}x "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
