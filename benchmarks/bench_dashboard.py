"""Slider change to updated spectra, measured in the browser.

Serves the dashboard (``pn.serve(threaded=True)``, as ``hypoid serve`` does), opens it in
headless Chromium, and moves the Tp slider one step at a time with the keyboard (each step is a
new load, so every sweep is a cache miss).  The latency of one step runs from the ``keydown``
in the page to two animation frames after both spectra's marker data sources received the new
sweep from the server (the frame that draws it), all timed with the page's
``performance.now()``.  Goal (issue #15): median <= 0.2 s, p90 <= 0.3 s at the default resolution
(241 frequencies x 2 branches).

Also measured per step, from the key press to the next one (the step and its aftermath: the
inspector's redraw, the verdict): the CPU time of this process (the server; the Playwright client
in it polls only) and of its child processes (Chromium and the Playwright driver).  On a shared
2-core machine these are steadier than the latencies, and every CPU second the page or the server
spends is one the other cannot (the sweep's two threads need both cores).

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


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's descendants so far (Chromium, Playwright's driver)."""
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        pid = int(stat.parent.name)
        parent[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
    me, total = os.getpid(), 0.0
    for pid in cpu:
        p = pid
        while p in parent and p != me and p > 1:
            p = parent[p]
        if p == me and pid != me:
            total += cpu[pid]
    return total


def measure(steps: int, pause: float, key: str = "ArrowRight") -> dict:
    with served_dashboard() as (url, sessions), browser_page() as page:
        t0 = time.perf_counter()
        page.goto(url)
        wait_for_spectra(page)
        first_view = time.perf_counter() - t0
        time.sleep(pause)  # let the first page settle (inspector, verdict)
        handle = slider_handle(page, "tp-slider")
        handle.focus()
        lat, loads, arrivals, server_cpu, browser_cpu = [], [], [], [], []
        for i in range(steps):
            c0, b0 = time.process_time(), children_cpu()
            arm_timer(page)
            page.keyboard.press(key)
            dt, arrived = timer_result(page, split=True)
            d = sessions[-1]
            lat.append(dt)
            arrivals.append(arrived)
            loads.append(round(d.params.tp, 4))
            time.sleep(pause)  # a person looks before moving again; the inspector finishes meanwhile
            server_cpu.append(time.process_time() - c0)
            browser_cpu.append(children_cpu() - b0)
            print(f"step {i + 1:2d}: Tp -> {d.params.tp:.2f}  slider-to-spectra {dt * 1000:6.0f} ms "
                  f"(data in page at {arrived * 1000:4.0f} ms; sweep {d.runner.run.seconds * 1000:4.0f} ms on the "
                  f"server); CPU of the step: server {server_cpu[-1]:.2f} s, browser {browser_cpu[-1]:.2f} s",
                  flush=True)
        errors = list(page.errors)
    lat_sorted = sorted(lat)
    return {"first_view_s": first_view, "latencies_s": lat, "loads": loads,
            "median_s": statistics.median(lat), "median_arrival_s": statistics.median(arrivals),
            "arrivals_s": arrivals, "p90_s": lat_sorted[int(0.9 * (len(lat) - 1))],
            "max_s": max(lat), "goal_median_s": 0.2, "goal_p90_s": 0.3, "console_errors": errors,
            "server_cpu_s": server_cpu, "browser_cpu_s": browser_cpu,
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
          f"p90 {r['p90_s'] * 1000:.0f} ms, max {r['max_s'] * 1000:.0f} ms (goal: median <= 200 ms, p90 <= 300 ms; "
          f"new data in the page at median {r['median_arrival_s'] * 1000:.0f} ms, the rest is painting; "
          f"load average {r['loadavg'][0]:.1f} on {r['cpus']} cores)")
    print(f"CPU per step (key press to the next one, {args.pause:g} s pause included): median server "
          f"{statistics.median(r['server_cpu_s']):.2f} s, browser {statistics.median(r['browser_cpu_s']):.2f} s")
    if r["console_errors"]:
        print(f"console errors: {r['console_errors']}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
