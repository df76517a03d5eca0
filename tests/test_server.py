"""``hypoid serve`` under several users: a real server process, real browser sessions.

The server runs as ``hypoid serve`` in a subprocess (so its memory is its own and measurable
with psutil) with a work limit and short session lifetimes; its ``/hypoid/status`` endpoint
reports the live session count.  Pages are Playwright tabs of one headless Chromium.  What a
page plots is read from BokehJS's data sources and compared with :func:`hypoid.solve.sweep` of that
page's own parameters, computed here independently of the server.
"""
from __future__ import annotations

import json
import statistics
import time
import urllib.request
from urllib.parse import parse_qs, urlparse

import numpy as np
import pytest

import hypoid
from hypoid.components.parameters import SweepParameters, case_from_key
from dashboard_browser import (chromium_path, drag_tp, hypoid_server, page_url, spectrum_data,
                              wait_for_spectra, wait_until)

psutil = pytest.importorskip("psutil")
pytest.importorskip("playwright")
pytestmark = [pytest.mark.ui,
              pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")]

#: Work limit of the test server (points x periods): the default sweep (482 points x 500
#: periods = 241,000) runs, a 0.005 grid (962 x 500 = 481,000) is refused.
MAX_WORK = 300_000
#: Eight sessions, eight different loads (none is the warm-up's 2.01).
LOADS = (1.0, 1.2, 1.4, 1.6, 1.8, 2.2, 2.6, 3.0)
#: A second round of four sessions, other loads, after the first has warmed the server.
LOADS_AGAIN = (1.1, 1.5, 1.9, 2.7)
#: Allowed RSS growth over a second round of four sessions (opened, swept, closed), measured from
#: the end of the first round.  The first round legitimately raises RSS for good (~60 MB here:
#: thread-pool threads, code paths first run concurrently, allocator pools that CPython does not
#: give back while partly used); a second round adds ~3 MB.  Before the link-registry fix each
#: closed session kept ~8-12 MB: four such sessions exceed this margin.
RSS_MARGIN_MB = 25
#: RSS samples (MB) of the eight-session test, for the memory test after it.
MEASURED: dict = {}
#: The frequency grid of the many-session tests (31 frequencies, not the default 241): what they
#: test is sessions, threads and memory, and sixteen tabs on the default grid cost ~6 min of
#: sweeps on two cores, here and in the reference sweeps the pages are compared with.
GRID = {"w_min": 0.7, "w_max": 1.3, "w_step": 0.02}
#: How long a tab may wait for its page (ms) and then for its first spectra (s) while the
#: other tabs of a round are being built before it.
OPEN_TIMEOUT_MS, FIRST_VIEW_TIMEOUT_S = 180_000, 180.0
GRID_QUERY = "".join(f"&{k}={v}" for k, v in GRID.items())


def _status(base: str) -> dict:
    with urllib.request.urlopen(base + "hypoid/status", timeout=10) as r:
        return json.loads(r.read())


def _status_is(base: str, key: str, value) -> bool:
    """Whether the server's status reports ``key == value``; False while the server is too busy
    to answer within the request's timeout (it is polled again)."""
    try:
        return _status(base)[key] == value
    except (TimeoutError, OSError):  # urllib's URLError is an OSError
        return False


def _wait(predicate, timeout: float, what: str):
    return wait_until(predicate, what, timeout)


def _rss_mb(proc) -> float:
    samples = []
    for _ in range(3):
        samples.append(proc.memory_info().rss / 2**20)
        time.sleep(0.3)
    return statistics.median(samples)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``hypoid serve`` in a subprocess whose working directory must stay empty."""
    cwd = tmp_path_factory.mktemp("server-cwd")
    log = tmp_path_factory.mktemp("server-log") / "serve.log"
    with hypoid_server("--max-work", str(MAX_WORK), "--check-unused-sessions", "500",
                       "--unused-session-lifetime", "1000", cwd=cwd, log=log) as (base, proc):
        assert _status(base)["max_work"] == MAX_WORK
        yield {"base": base, "proc": psutil.Process(proc.pid), "cwd": cwd, "log": log}


def _open(browser, url, wait_until="load"):
    page = browser.new_page(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    page.errors, page.failed, page.external = [], [], []
    # a request this offline machine cannot resolve is recorded (and printed) apart from page errors
    page.on("requestfailed", lambda r: page.failed.append(r.url))
    # the page must need nothing but this server (an offline site has nothing else)
    here = urlparse(url).netloc
    page.on("request", lambda r: None if urlparse(r.url).netloc == here or r.url.startswith(("data:", "blob:"))
            else page.external.append(r.url))
    page.on("console", lambda m: page.errors.append(m.text)
            if m.type == "error" and "ERR_NAME_NOT_RESOLVED" not in m.text else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    # Bokeh builds each session's document on the server's one event loop, one at a time (~3 s
    # of CPU each here): with eight tabs opening at once the last waits for seven builds
    page.goto(url, wait_until=wait_until, timeout=OPEN_TIMEOUT_MS)
    return page


def _expected(tp: float, **kw) -> hypoid.SweepResult:
    """The sweep a page with load ``tp`` (mesh from Table 2 at tp) must show, computed here."""
    p = SweepParameters(tp=tp, **kw)
    return hypoid.sweep(case_from_key(p.key()), p.frequencies(), direction="both", method=p.method)


def _page_tp(page) -> float:
    return float(parse_qs(urlparse(page_url(page)).query)["tp"][0])


def _shows(page, result, var="fd_std") -> bool:
    """The page plots exactly ``result`` (both branches)."""
    shown = spectrum_data(page, var)
    if not shown or len(shown["value"]) != 2 * result.frequency.size:
        return False
    value, branch = np.array(shown["value"], dtype=float), np.array(shown["branch"])
    return all(np.allclose(value[branch == d], result.branch(d)[var].values, rtol=1e-9, atol=1e-12,
                           equal_nan=True) for d in ("up", "down"))


def _alert_texts(page, kind: str) -> list[str]:
    return page.locator(f".alert-{kind} p").all_inner_texts()


def _moved_load(page, tp: float) -> float:
    """The page's new Tp after a drag from ``tp``; a drag can be lost while the tab is still
    laying out, so it is repeated (up to twice)."""
    for attempt in range(3):
        try:
            return _wait(lambda: _page_tp(page) != tp and _page_tp(page), 20, f"a new Tp from {tp} in the URL")
        except AssertionError:
            if attempt == 2:
                raise
            drag_tp(page)


def test_eight_concurrent_sessions_get_their_own_results_and_are_discarded(server, browser):
    base, proc = server["base"], server["proc"]
    # warm-up: one session through the same path (first view, then a threaded sweep), closed
    page = _open(browser, base + "?tp=2.01" + GRID_QUERY)
    wait_for_spectra(page)
    page.locator(".tp-slider .noUi-handle").first.focus()
    page.keyboard.press("ArrowRight")
    _wait(lambda: _shows(page, _expected(2.02, **GRID)), 60, "the warm-up sweep")
    page.close()
    _wait(lambda: _status_is(base, "sessions", 0), 60, "the warm-up session to be discarded")
    _wait(lambda: _status_is(base, "dashboards", 0), 60, "the warm-up dashboard to be collected")
    baseline = _rss_mb(proc)

    t0 = time.perf_counter()
    pages = [_open(browser, base + f"?tp={tp}{GRID_QUERY}", wait_until="commit") for tp in LOADS]  # all loading at once
    for page in pages:
        wait_for_spectra(page, FIRST_VIEW_TIMEOUT_S)
    assert _status(base)["sessions"] == len(LOADS)
    for page, tp in zip(pages, LOADS):  # first views: each its own load
        assert _page_tp(page) == tp
        _wait(lambda: _shows(page, _expected(tp, **GRID)), 30, f"the first view at Tp {tp}")
    opened = time.perf_counter() - t0
    rss_open = _rss_mb(proc)

    # all eight move their load at once: eight sweeps in flight on the server's thread pool
    t1 = time.perf_counter()
    for page in pages:  # all eight move their load at once
        drag_tp(page)
    moved = {tp: _moved_load(page, tp) for page, tp in zip(pages, LOADS)}
    expected = {}

    def own_result(page, tp):  # the page's Tp now (a repeated drag may have moved it twice)
        moved[tp] = now = _page_tp(page)
        if now not in expected:
            expected[now] = _expected(now, **GRID)
        return _shows(page, expected[now]) and _shows(page, expected[now], "fd_mean")

    for page, tp in zip(pages, LOADS):
        _wait(lambda: own_result(page, tp), 90, f"the sweep of the page opened at Tp {tp}")
    expected = {tp: expected[moved[tp]] for tp in LOADS}
    concurrent = time.perf_counter() - t1
    # and none shows another's: the eight results differ pairwise
    assert len(set(moved.values())) == len(LOADS)
    maxima = [float(np.nanmax(expected[tp].dataset["fd_std"].values)) for tp in LOADS]
    assert len({round(m, 6) for m in maxima}) == len(LOADS)
    assert all(page.errors == [] for page in pages), [page.errors for page in pages]

    failed = sorted({u for page in pages for u in page.failed})
    external = sorted({u for page in pages for u in page.external})
    for page in pages:
        page.close()
    t2 = time.perf_counter()
    _wait(lambda: _status_is(base, "sessions", 0), 60, "the eight sessions to be discarded")
    # and their dashboards with them (the warm-up's too): nothing keeps a closed session alive
    _wait(lambda: _status_is(base, "dashboards", 0), 60, "the closed sessions' dashboards to be collected")
    released = time.perf_counter() - t2
    after = _rss_mb(proc)
    print(f"\nRSS baseline {baseline:.0f} MB, 8 sessions open {rss_open:.0f} MB, after closing {after:.0f} MB "
          f"(+{after - baseline:.1f} MB, margin {RSS_MARGIN_MB}); 8 pages opened in {opened:.1f} s, "
          f"8 concurrent sweeps plotted in {concurrent:.1f} s, sessions discarded {released:.1f} s after close; "
          f"failed requests: {failed[:5]}")
    assert rss_open > baseline  # the measurement sees sessions at all
    # also sessions re-created because their tab connected after the 1 s unused-session lifetime
    assert external == [], external[:5]
    MEASURED.update(baseline=baseline, open=rss_open, after=after)


def test_another_round_of_sessions_leaves_the_server_memory_where_it_was(server, browser):
    """No growth over many opened and closed sessions: a second round of four comes back to
    the memory the first round ended on, and every dashboard object is collected."""
    if not MEASURED:
        pytest.skip("needs the eight-session test to have run")
    base, proc = server["base"], server["proc"]
    pages = [_open(browser, base + f"?tp={tp}{GRID_QUERY}", wait_until="commit") for tp in LOADS_AGAIN]
    for page, tp in zip(pages, LOADS_AGAIN):
        wait_for_spectra(page, FIRST_VIEW_TIMEOUT_S)
        _wait(lambda: _shows(page, _expected(tp, **GRID)), 60, f"the first view at Tp {tp}")
    assert _status(base)["dashboards"] == len(LOADS_AGAIN)
    for page in pages:  # each runs a threaded sweep too, as in the first round
        drag_tp(page)
    for page, tp in zip(pages, LOADS_AGAIN):
        _moved_load(page, tp)
    for page in pages:
        _wait(lambda: _shows(page, _expected(_page_tp(page), **GRID)), 90, "the sweep after the drag")
    rss_open = _rss_mb(proc)
    external = sorted({u for page in pages for u in page.external})
    for page in pages:
        page.close()
    assert external == [], external[:5]
    _wait(lambda: _status_is(base, "sessions", 0), 60, "the second round's sessions to be discarded")
    _wait(lambda: _status_is(base, "dashboards", 0), 60, "the second round's dashboards to be collected")
    after = _rss_mb(proc)
    print(f"\nRSS after round 1 {MEASURED['after']:.0f} MB, round 2 open {rss_open:.0f} MB, after round 2 "
          f"{after:.0f} MB (+{after - MEASURED['after']:.1f} MB, margin {RSS_MARGIN_MB})")
    assert after - MEASURED["after"] < RSS_MARGIN_MB


def test_request_above_the_work_limit_is_refused_and_the_plot_kept(server, browser):
    page = _open(browser, server["base"])
    wait_for_spectra(page)
    default = _expected(2.01)
    _wait(lambda: _shows(page, default), 30, "the default sweep")
    select = page.locator("select").filter(has=page.locator("option", has_text="0.0025")).first
    select.select_option("0.005")  # 962 points x 500 periods = 481,000 > 300,000
    message = _wait(lambda: [t for t in _alert_texts(page, "danger") if "refused" in t], 30, "the refusal")[0]
    assert "481,000" in message and "300,000" in message and "Traceback" not in message
    # the refusal is decided before any sweep starts and arrives with the same update: no wait
    assert _shows(page, default) and _shows(page, default, "fd_mean")  # the last good result stays
    select.select_option("0.02")  # back under the limit: the server still serves this session
    _wait(lambda: _shows(page, _expected(2.01, w_step=0.02)), 60, "the 0.02 grid")
    _wait(lambda: not page.locator(".alert-danger").first.is_visible(), 10, "the message to go")
    # a download is generated in memory, streamed, and leaves nothing on the server
    with page.expect_download() as info:
        page.locator("button:has-text('Download CSV')").click()
    assert info.value.suggested_filename.endswith(".csv")
    assert page.errors == []
    page.close()


def test_bad_url_values_show_a_message_and_a_good_result(server, browser):
    default = _expected(2.01)
    page = _open(browser, server["base"] + "?tp=9&zeta=abc")  # each rejected by its widget's bounds
    wait_for_spectra(page)
    warning = _wait(lambda: _alert_texts(page, "warning"), 30, "the URL warning")[0]
    assert "not applied" in warning and "tp=9" in warning and "zeta='abc'" in warning
    _wait(lambda: _shows(page, default), 30, "the default sweep")
    page.goto(server["base"] + "?w_min=3&w_max=1")  # each valid, together an empty range
    wait_for_spectra(page)
    texts = _wait(lambda: [t for t in _alert_texts(page, "warning") + _alert_texts(page, "danger")
                           if "w_max" in t], 30, "the range message")
    assert all("Traceback" not in t for t in texts) and any("below w_min" in t for t in texts)
    _wait(lambda: _shows(page, default), 30, "the defaults instead of an empty page")
    assert page.errors == []
    page.close()


def test_the_server_wrote_no_files_and_logged_no_traceback(server):
    _wait(lambda: _status(server["base"])["sessions"] == 0, 30, "all sessions discarded")
    assert list(server["cwd"].iterdir()) == []
    log = server["log"].read_text()
    assert "Traceback" not in log and "Error" not in log, log
