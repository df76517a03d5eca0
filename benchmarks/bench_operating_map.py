"""The operating map: first coarse map on screen after opening the tab, and the full 48-load map.

1. Serves the dashboard (``pn.serve(threaded=True)``), opens it in headless Chromium at the
   defaults (241 frequencies), waits for the spectra, then clicks the "Operating map" tab and
   times, with the page's clock, from the click to the first map (12 loads) in BokehJS, and to
   the refined map (48 loads).  Goal: coarse map <= 3 s after opening the tab.
2. ``hypoid.operating_map`` of 48 loads x 241 frequencies x 2 directions on the local cores,
   from an empty row cache (each row a fresh up/down sweep).  Goal: <= 10 s on 2 cores.
   The same map is timed again with every row from the cache (what a refinement or a return
   to earlier parameters costs).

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

#: JS: on the next click, time (page clock, each animation frame) until the map's cell source holds
#: 12 and then 48 distinct loads: window.__map = {coarse, fine} in ms.
JS_ARM = """() => {
  window.__map = {};
  const loads = () => {
    for (const doc of Bokeh.documents) {
      const src = doc.get_model_by_name('map-cells');
      if (!src) continue;
      const d = src.data instanceof Map ? Object.fromEntries(src.data) : src.data;
      return d.tp ? new Set(Array.from(d.tp)).size : 0;
    }
    return 0;
  };
  document.addEventListener('click', () => {
    const t0 = performance.now();
    const tick = () => {
      const n = loads();
      if (n >= 12 && window.__map.coarse === undefined) window.__map.coarse = performance.now() - t0;
      if (n >= 48) { window.__map.fine = performance.now() - t0; return; }
      requestAnimationFrame(tick);
    };
    tick();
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


def engine_figures() -> dict:
    import hypoid
    from hypoid.analysis.operating_map import operating_map, refinement_levels
    from hypoid.studies.backends import make_backend

    case = hypoid.LoadCase.from_table(2.01, zeta=0.04)
    loads = refinement_levels(*hypoid.default_table().tp_range)[-1]
    w = hypoid.frequency_grid()
    hypoid.sweep(case, hypoid.frequency_grid(0.9, 1.0, 0.05))  # kernels loaded before timing
    rows: dict = {}
    t0 = time.perf_counter()
    ds = operating_map(case, loads=loads, frequencies=w, rows=rows, backend=make_backend("local"))
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    operating_map(case, loads=loads, frequencies=w, rows=rows)
    cached = time.perf_counter() - t0
    return {"loads": int(ds.sizes["tp"]), "frequencies": int(ds.sizes["frequency"]), "directions": 2,
            "cores": os.cpu_count(), "cold_s": cold, "cached_s": cached}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-browser", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    out = {"engine": engine_figures()}
    e = out["engine"]
    print(f"operating map {e['loads']} loads x {e['frequencies']} frequencies x 2 directions on {e['cores']} cores: "
          f"{e['cold_s']:.2f} s from an empty row cache (goal <= 10 s), {e['cached_s']:.3f} s from the cache", flush=True)
    if not args.skip_browser:
        out["browser"] = b = browser_figures()
        print(f"dashboard: first coarse map (12 loads) {b['coarse_s']:.2f} s after opening the tab (goal <= 3 s), "
              f"refined to 48 loads after {b['refined_s']:.2f} s; title: {b['title']}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
