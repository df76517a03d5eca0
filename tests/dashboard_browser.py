"""Driving the served dashboard in headless Chromium (shared by tests/test_ui.py and
benchmarks/bench_dashboard.py).

Panel renders inside shadow DOM, so the page's text is not in ``body.innerText``; Playwright's
CSS locators pierce open shadow roots, and the plotted data is read from BokehJS itself
(``Bokeh.documents``), which is what the canvas draws.
"""
from __future__ import annotations

import shutil
import socket
import time
from contextlib import contextmanager
from pathlib import Path

from helpers import stop_process

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]


def chromium_path() -> str | None:
    return shutil.which("chromium") or ("/usr/bin/chromium" if shutil.os.path.exists("/usr/bin/chromium") else None)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def served_dashboard(port: int | None = None, factory=None):
    """Serve a fresh :class:`Dashboard` per session on a free port (``pn.serve(threaded=True)``);
    yields ``(url, sessions)`` where ``sessions`` collects the dashboards created."""
    import panel as pn

    from hypoid.components.dashboard import Dashboard, ensure_thread_pool

    port = port or free_port()
    sessions = []
    had_threads = pn.config.nthreads
    ensure_thread_pool()

    def app():
        d = (factory or Dashboard)()
        sessions.append(d)
        return d.template()

    pn.serve(app, port=port, address="127.0.0.1", threaded=True, show=False, start=True,
                      websocket_origin=[f"127.0.0.1:{port}"])
    try:
        _wait_listening(port)
        yield f"http://127.0.0.1:{port}/", sessions
    finally:
        pn.state.reset()  # stops this server (kill_all_servers) and clears caches and sessions
        pn.config.nthreads = had_threads


@contextmanager
def hypoid_server(*args: str, cwd, log, timeout: float = 90.0):
    """``hypoid serve --port P *args`` in a subprocess (output to the file ``log``, working
    directory ``cwd``; ``HYPOID_MAX_WORK`` unset), up once ``/hypoid/status`` answers; yields
    ``(base_url, Popen)`` and stops it afterwards."""
    import json
    import os
    import subprocess
    import urllib.request

    port = free_port()
    env = {k: v for k, v in os.environ.items() if k != "HYPOID_MAX_WORK"}
    with open(log, "w") as out:
        proc = subprocess.Popen(["hypoid", "serve", "--port", str(port), *args], cwd=cwd, env=env,
                                stdout=out, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}/"
    try:
        def up():
            if proc.poll() is not None:
                raise AssertionError(f"server exited: {Path(log).read_text()}")
            try:
                with urllib.request.urlopen(base + "hypoid/status", timeout=10) as r:
                    return json.loads(r.read())
            except OSError:
                return None

        wait_until(up, "the server", timeout)
        yield base, proc
    finally:
        stop_process(proc, 20)


def page_url(page) -> str:
    """The page's own location.  Not ``page.url``: the sync Playwright API updates that from
    browser events only while a Playwright call runs (playwright-python's "time.sleep() leads to
    outdated state"), so a ``history.pushState`` seen while polling with ``time.sleep`` shows up
    only at the next call — a URL that looks one interaction behind."""
    return page.evaluate("() => location.href")


def wait_until(predicate, what: str, timeout: float = 60.0):
    """The first truthy value of ``predicate()`` (polled), or AssertionError naming ``what``
    after ``timeout`` s: the page and the server update asynchronously."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _wait_listening(port: int, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"server on port {port} did not start")


@contextmanager
def browser_page(viewport=(1500, 1100)):
    """A Chromium page collecting console errors and page errors in ``page.errors``."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]},
                                    accept_downloads=True)
            page.errors = []
            page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: page.errors.append(str(e)))
            yield page
        finally:
            browser.close()


def only_local(page, url: str) -> list:
    """Abort every request of ``page`` to a host other than ``url``'s; returns the list the
    aborted addresses are collected in (must stay empty: the dashboard works offline)."""
    external = []

    def route(r):
        if r.request.url.startswith(url) or r.request.url.startswith(("data:", "blob:")):
            r.continue_()
        else:
            external.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    return external


# -- reading what BokehJS plots ----------------------------------------------------------------
#: JS: the impact-marker data of a spectrum ('fd_std' or 'fd_mean'), read from its named
#: ColumnDataSource: {frequency, value, type, branch} or null.
JS_SPECTRUM = """(v) => {
  if (!window.Bokeh || !Bokeh.documents) return null;
  for (const doc of Bokeh.documents) {
    const m = doc.get_model_by_name('markers-' + v);
    if (!m) continue;
    const d = m.data instanceof Map ? Object.fromEntries(m.data) : m.data;
    return {frequency: Array.from(d.frequency), value: Array.from(d.value), type: Array.from(d.type),
            branch: Array.from(d.branch)};
  }
  return null;
}"""

#: JS: page coordinates of data point (x, y) on the spectrum figure of ``v``.
JS_POINT_XY = """([v, x, y]) => {
  for (const doc of Bokeh.documents) {
    const fig = doc.get_model_by_name('spectrum-' + v);
    if (!fig) continue;
    const view = Bokeh.index.find_one(fig);
    if (!view) return null;
    const sx = view.frame.x_scale.compute(x), sy = view.frame.y_scale.compute(y);
    const rect = view.canvas_view.el.getBoundingClientRect();
    return [rect.left + sx, rect.top + sy];
  }
  return null;
}"""

#: JS: start timing: the next keydown is t0; t1 is two animation frames after both spectra's
#: marker sources received new data from the server (the frame that draws them).
JS_ARM_TIMER = """() => {
  window.__lat = {t0: null, t1: null, tdata: null, seen: new Set()};
  if (!window.__lat_installed) {
    window.__lat_installed = true;
    document.addEventListener('keydown', () => { __lat.t0 = performance.now(); }, true);
    for (const doc of Bokeh.documents) doc.on_change((e) => {
      const L = window.__lat;
      if (L.t0 === null || L.t1 !== null || e.attr !== 'data' || !e.model || !e.model.name) return;
      if (!e.model.name.startsWith('markers-')) return;
      L.seen.add(e.model.name);
      if (L.seen.size === 2 && L.tdata === null) L.tdata = performance.now();
      if (L.seen.size === 2)
        requestAnimationFrame(() => requestAnimationFrame(() => { L.t1 = performance.now(); }));
    });
  }
}"""


def arm_timer(page) -> None:
    page.evaluate(JS_ARM_TIMER)


def timer_result(page, timeout: float = 30.0, split: bool = False):
    """Seconds from the armed keydown to the spectra drawn with new data (with ``split``:
    also the part until the new data had arrived in the page, before painting).

    The page waits for it (Playwright's ``wait_for_function``, polled in the page at each
    animation frame) and answers once: polling from here would run Python every few ms in the
    process that also serves the dashboard in these tests, competing with it for the GIL."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        handle = page.wait_for_function(
            "() => window.__lat && window.__lat.t1 !== null ? "
            "[window.__lat.t1 - window.__lat.t0, window.__lat.tdata - window.__lat.t0] : null",
            timeout=timeout * 1000)
    except PlaywrightTimeout:
        raise TimeoutError("the spectra did not update") from None
    r = handle.json_value()
    return (r[0] / 1000.0, r[1] / 1000.0) if split else r[0] / 1000.0


def spectrum_data(page, var: str = "fd_std"):
    return page.evaluate(JS_SPECTRUM, var)


def wait_for_spectra(page, timeout: float = 60.0) -> dict:
    """Wait until both spectra have data; returns {'fd_std': ..., 'fd_mean': ...}."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        data = {v: spectrum_data(page, v) for v in ("fd_std", "fd_mean")}
        if all(d and len(d["value"]) > 0 for d in data.values()):
            return data
        time.sleep(0.1)
    raise TimeoutError("spectra did not show data")


def point_xy(page, var: str, x: float, y: float):
    return page.evaluate(JS_POINT_XY, [var, x, y])


def slider_handle(page, css_class: str):
    """The noUiSlider handle of the Panel slider carrying ``css_class``."""
    return page.locator(f".{css_class} .noUi-handle").first


def drag_tp(page, dx: float = 25) -> None:
    """Drag the Tp slider by ``dx`` pixels (mouse events need no focus, unlike key presses)."""
    page.bring_to_front()
    box = slider_handle(page, "tp-slider").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y, steps=3)
    page.mouse.up()


#: JS: the label of a spectrum's axis ('xaxis-fd_std', 'yaxis-fd_mean', ... as the figure names them).
JS_AXIS_LABEL = """(name) => {
  for (const doc of Bokeh.documents) {
    const a = doc.get_model_by_name(name);
    if (a) return a.axis_label;
  }
  return null;
}"""


def axis_label(page, var: str = "fd_std", axis: str = "x"):
    return page.evaluate(JS_AXIS_LABEL, f"{axis}axis-{var}")


# -- the operating map ---------------------------------------------------------------------------
#: JS: the map's cells as BokehJS holds them ({w, tp, x, y, label, ...} or null), its title, and
#: the colour each cell's label maps to through the glyph's own factor colour mapper, and the view
#: range (``view``: x start, x end, y start, y end, in axis units).
JS_MAP = """() => {
  if (!window.Bokeh || !Bokeh.documents) return null;
  for (const doc of Bokeh.documents) {
    const src = doc.get_model_by_name('map-cells');
    if (!src) continue;
    const d = src.data instanceof Map ? Object.fromEntries(src.data) : src.data;
    const fig = doc.get_model_by_name('operating-map');
    let colors = null;
    for (const r of fig.renderers) {
      if (r.data_source !== src) continue;
      const cmap = r.glyph.fill_color.transform;
      const lut = new Map(cmap.factors.map((f, i) => [f, cmap.palette[i]]));
      colors = Array.from(d.label).map((l) => lut.get(l));
    }
    const out = {title: fig.title.text, colors: colors, ylabel: doc.get_model_by_name('yaxis-map').axis_label,
                 xlabel: doc.get_model_by_name('xaxis-map').axis_label,
                 view: [fig.x_range.start, fig.x_range.end, fig.y_range.start, fig.y_range.end]};
    for (const k of ['w', 'tp', 'x', 'y', 'label', 'type_up', 'type_down']) out[k] = Array.from(d[k]);
    return out;
  }
  return null;
}"""

#: JS: page coordinates of the point (x, y), in the map's axis units.
JS_MAP_XY = """([x, y]) => {
  for (const doc of Bokeh.documents) {
    const fig = doc.get_model_by_name('operating-map');
    if (!fig) continue;
    const view = Bokeh.index.find_one(fig);
    if (!view) return null;
    const rect = view.canvas_view.el.getBoundingClientRect();
    return [rect.left + view.frame.x_scale.compute(x), rect.top + view.frame.y_scale.compute(y)];
  }
  return null;
}"""


def map_data(page):
    return page.evaluate(JS_MAP)


def wait_for_map(page, loads: int, timeout: float = 240.0) -> dict:
    """Wait until the page's map shows ``loads`` loads; returns :data:`JS_MAP`'s data."""
    def shown():
        m = map_data(page)
        return m if m and len(set(m["tp"])) == loads else None

    return wait_until(shown, f"the operating map with {loads} loads", timeout)


def map_xy(page, x: float, y: float):
    return page.evaluate(JS_MAP_XY, [x, y])
