"""Screenshot of the dashboard's default view (Tp 2.01, zeta 0.04) in headless Chromium, for
the README: ``python scripts/dashboard_screenshot.py [assets/dashboard.png]``."""
from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from dashboard_browser import browser_page, served_dashboard, wait_for_spectra  # noqa: E402


def main(out: str = str(ROOT / "assets" / "dashboard.png")) -> int:
    with served_dashboard() as (url, sessions), browser_page(viewport=(1400, 1850)) as page:
        page.goto(url)
        wait_for_spectra(page)
        d = sessions[-1]
        # wait for the jump shading, the verdict and the inspector's four plots
        end = time.monotonic() + 60
        while (d.runner.jumps is None or page.locator("canvas").count() < 12) and time.monotonic() < end:
            time.sleep(0.2)
        time.sleep(2.0)  # last paints
        page.screenshot(path=out, full_page=True)
        if page.errors:
            print(f"console errors: {page.errors}", file=sys.stderr)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
