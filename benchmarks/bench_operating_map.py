"""The operating map: first coarse map on screen after opening the tab, and the full 48-load map.

1. Serves the dashboard (``pn.serve(threaded=True)``), opens it in headless Chromium at the
   defaults (241 frequencies), waits for the spectra, then clicks the "Operating map" tab and
   times, with the page's clock, from the click to the first map (12 loads on every 4th
   frequency) in BokehJS, and to the full map (48 loads x 241 frequencies).  Goal: coarse map
   <= 3 s after opening the tab.
2. ``hypoid.operating_map`` of the coarse level (12 loads x 61 frequencies) and of 48 loads x 241
   frequencies x 2 directions on the local cores, from an empty row cache (each row a fresh
   up/down sweep).  Goal for the latter: <= 10 s on 2 cores.  The 48-load map is timed again
   with every row from the cache (what a refinement or a return to earlier parameters costs).
   The process CPU time beside each wall time is steadier on a shared machine.

    python benchmarks/bench_operating_map.py [--skip-browser] [--json out.json]

Prints what it measures; exits 0 whatever it measures (speed is not asserted anywhere).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from dashboard_browser import browser_page, map_data, served_dashboard, wait_for_spectra, wait_until  # noqa: E402

#: JS: on the next click, time (page clock) until the map's cell source holds 12 and then 48
#: distinct loads: window.__map = {coarse, fine} in ms.  Listens to the source's data changes (a
#: polling loop on animation frames would itself cost the page a core's fraction to measure).
JS_ARM = """() => {
  window.__map = {};
  const find = () => {
    for (const doc of Bokeh.documents) {
      const src = doc.get_model_by_name('map-cells');
      if (src) return src;
    }
    return null;
  };
  document.addEventListener('click', () => {
    const t0 = performance.now();
    const watch = () => {
      const src = find();
      if (!src) return setTimeout(watch, 20);  // the tab's models are not built yet
      src.connect(src.properties.data.change, () => {
        const d = src.data instanceof Map ? Object.fromEntries(src.data) : src.data;
        const n = d.tp ? new Set(Array.from(d.tp)).size : 0, t = performance.now() - t0;
        if (n >= 12 && window.__map.coarse === undefined) window.__map.coarse = t;
        if (n >= 48 && window.__map.fine === undefined) window.__map.fine = t;
      });
    };
    watch();
  }, {once: true, capture: true});
}"""


def browser_figures() -> dict:
    from hypoid.components import map_runner

    map_runner.ROWS.clear()
    with served_dashboard() as (url, sessions), browser_page() as page:
        page.set_default_timeout(300_000)
        page.goto(url)
        wait_for_spectra(page, timeout=300)
        tab = page.locator(".bk-tab:has-text('Operating map')").first
        page.evaluate(JS_ARM)
        tab.click()
        times = wait_until(lambda: page.evaluate("() => window.__map.fine !== undefined && window.__map"),
                           "the refined map", timeout=600)
        title = map_data(page)["title"]
    return {"coarse_s": times["coarse"] / 1000.0, "refined_s": times["fine"] / 1000.0, "title": title}


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def engine_figures() -> dict:
    import hypoid
    from hypoid.analysis.operating_map import operating_map, refinement_plan
    from hypoid.studies.backends import make_backend

    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    w = hypoid.frequency_grid()
    (coarse_loads, coarse_w), _, (loads, _) = refinement_plan(*hypoid.default_table().tp_range, w)
    hypoid.sweep(case, hypoid.frequency_grid(0.9, 1.0, 0.05))  # kernels loaded before timing
    _, coarse, coarse_cpu = _timed(lambda: operating_map(case, loads=coarse_loads, frequencies=coarse_w, rows={},
                                                         backend=make_backend("local")))
    rows: dict = {}
    ds, cold, cold_cpu = _timed(lambda: operating_map(case, loads=loads, frequencies=w, rows=rows,
                                                      backend=make_backend("local")))
    _, cached, _ = _timed(lambda: operating_map(case, loads=loads, frequencies=w, rows=rows))
    return {"loads": int(ds.sizes["tp"]), "frequencies": int(ds.sizes["frequency"]), "directions": 2,
            "coarse_loads": int(coarse_loads.size), "coarse_frequencies": int(coarse_w.size),
            "cores": os.cpu_count(), "coarse_s": coarse, "coarse_cpu_s": coarse_cpu, "cold_s": cold,
            "cold_cpu_s": cold_cpu, "cached_s": cached, "load_average": os.getloadavg()[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-browser", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    out = {"engine": engine_figures()}
    e = out["engine"]
    print(f"load average {e['load_average']:.1f} on {e['cores']} cores", flush=True)
    print(f"coarse level {e['coarse_loads']} loads x {e['coarse_frequencies']} frequencies x 2 directions: "
          f"{e['coarse_s']:.2f} s ({e['coarse_cpu_s']:.2f} s CPU) from an empty row cache", flush=True)
    print(f"operating map {e['loads']} loads x {e['frequencies']} frequencies x 2 directions: "
          f"{e['cold_s']:.2f} s ({e['cold_cpu_s']:.2f} s CPU) from an empty row cache (goal <= 10 s), "
          f"{e['cached_s']:.3f} s from the cache", flush=True)
    if not args.skip_browser:
        out["browser"] = b = browser_figures()
        print(f"dashboard: first coarse map (12 loads, thinned grid) {b['coarse_s']:.2f} s after opening the tab "
              f"(goal <= 3 s), full map (48 loads x 241 frequencies) after {b['refined_s']:.2f} s; "
              f"title: {b['title']}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
