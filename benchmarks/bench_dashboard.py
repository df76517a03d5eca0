"""Slider change to updated spectra, measured in the browser.

Serves the dashboard (``pn.serve(threaded=True)``, as ``hypoid serve`` does), opens it in
headless Chromium, and moves the Tp slider one step at a time with the keyboard (each step is a
new load, so every sweep is a cache miss).  The latency of one step runs from the ``keydown``
in the page to two animation frames after both spectra's marker data sources received the new
sweep from the server (the frame that draws it), all timed with the page's
``performance.now()``.  Goal: <= 0.5 s at the default resolution (241 frequencies x 2 branches).

    python benchmarks/bench_dashboard.py [--steps 15] [--pause 1.5] [--json out.json]

Prints one line per step and a summary (median, p90, max); exits 0 whatever it measures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from dashboard_browser import (arm_timer, browser_page, served_dashboard, slider_handle,  # noqa: E402
                               timer_result, wait_for_spectra)


def measure(steps: int, pause: float, key: str = "ArrowRight") -> dict:
    with served_dashboard() as (url, sessions), browser_page() as page:
        t0 = time.perf_counter()
        page.goto(url)
        wait_for_spectra(page)
        first_view = time.perf_counter() - t0
        time.sleep(pause)  # let the first page settle (inspector, verdict)
        handle = slider_handle(page, "tp-slider")
        handle.focus()
        lat, loads, arrivals = [], [], []
        for i in range(steps):
            arm_timer(page)
            page.keyboard.press(key)
            dt, arrived = timer_result(page, split=True)
            d = sessions[-1]
            lat.append(dt)
            arrivals.append(arrived)
            loads.append(round(d.params.tp, 4))
            print(f"step {i + 1:2d}: Tp -> {d.params.tp:.2f}  slider-to-spectra {dt * 1000:6.0f} ms "
                  f"(data in page at {arrived * 1000:4.0f} ms; sweep {d.runner.run.seconds * 1000:4.0f} ms on the server)", flush=True)
            time.sleep(pause)  # a person looks before moving again; the inspector finishes meanwhile
        errors = list(page.errors)
    lat_sorted = sorted(lat)
    return {"first_view_s": first_view, "latencies_s": lat, "loads": loads,
            "median_s": statistics.median(lat), "median_arrival_s": statistics.median(arrivals),
            "arrivals_s": arrivals, "p90_s": lat_sorted[int(0.9 * (len(lat) - 1))],
            "max_s": max(lat), "goal_s": 0.5, "console_errors": errors,
            "cpus": os.cpu_count(), "loadavg": os.getloadavg()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--pause", type=float, default=1.5, help="seconds between slider steps")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    r = measure(args.steps, args.pause)
    print(f"\nfirst view (page open to both spectra with data): {r['first_view_s']:.2f} s")
    print(f"slider-to-spectra over {len(r['latencies_s'])} steps: median {r['median_s'] * 1000:.0f} ms, "
          f"p90 {r['p90_s'] * 1000:.0f} ms, max {r['max_s'] * 1000:.0f} ms (goal <= 500 ms; new data in the "
          f"page at median {r['median_arrival_s'] * 1000:.0f} ms, the rest is painting; "
          f"load average {r['loadavg'][0]:.1f} on {r['cpus']} cores)")
    if r["console_errors"]:
        print(f"console errors: {r['console_errors']}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
