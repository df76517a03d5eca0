"""Screenshots of the dashboard on the paper's default case (Tp 2.01, zeta 0.04) in headless
Chromium, for the README: ``python scripts/dashboard_screenshot.py [assets/dashboard.png]`` (the
spectra and inspector) and ``python scripts/dashboard_screenshot.py --map [assets/operating_map.png]``
(the Operating map tab, once refined to its finest level and its boundary curves)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from dashboard_browser import browser_page, served_dashboard, wait_for_spectra  # noqa: E402


def _capture(page, out: str) -> None:
    time.sleep(2.0)  # last paints: nothing in the page signals them
    page.screenshot(path=out, full_page=True)
    if page.errors:
        print(f"console errors: {page.errors}", file=sys.stderr)


def main(out: str = str(ROOT / "assets" / "dashboard.png")) -> int:
    with served_dashboard() as (url, sessions), browser_page(viewport=(1400, 1850)) as page:
        page.goto(url, timeout=240_000)  # a fresh server compiles the kernels first when the cache is cold
        wait_for_spectra(page)
        d = sessions[-1]
        # wait for the jump shading, the verdict and the inspector's four plots
        end = time.monotonic() + 60
        while (d.runner.jumps is None or page.locator("canvas").count() < 12) and time.monotonic() < end:
            time.sleep(0.2)
        _capture(page, out)
    print(out)
    return 0


def operating_map(out: str = str(ROOT / "assets" / "operating_map.png")) -> int:
    with served_dashboard() as (url, sessions), browser_page(viewport=(1400, 1300)) as page:
        page.goto(url + "?tab=map", timeout=240_000)
        end = time.monotonic() + 600
        while time.monotonic() < end:
            m = sessions[-1].map_runner if sessions else None
            if m is not None and m.boundary is not None and not m.busy and m.dataset is not None:
                break
            time.sleep(0.5)
        else:
            print("the map did not finish within 600 s", file=sys.stderr)
            return 1
        _capture(page, out)
    print(out)
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(operating_map(*args[1:]) if args[:1] == ["--map"] else main(*args))
