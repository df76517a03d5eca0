"""``hypoid serve`` against what users send (issue #9): real server process, headless Chromium.

- the URL follows a change by itself, as one whole state: a link copied right after a drag
  opens exactly what the page shows;
- URL values are shown as text, never as HTML (nor silently dropped);
- a websocket message above the server's limit closes only its own connection: the server logs
  no error and goes on serving, and a table upload at the 1 MB limit still fits.
"""
from __future__ import annotations

import json
import time
import urllib.request
from urllib.parse import parse_qs, quote, urlparse

import pytest

from hypoid.components.parameters import HARMONIC_PARAMS, table_defaults
from dashboard_browser import (chromium_path, drag_tp, hypoid_server, page_url, spectrum_data,
                               wait_for_spectra, wait_until)
from hypoid.model.tables import MAX_TABLE_BYTES

pytest.importorskip("playwright")
pytestmark = [pytest.mark.ui,
              pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium (apt-get install chromium)")]

#: JS, before any page script: record every URL the page pushes to the history.
RECORD_PUSHES = """(() => {
  const push = history.pushState.bind(history);
  window.__pushed = [];
  history.pushState = (s, t, url) => { window.__pushed.push(String(url)); return push(s, t, url); };
})()"""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``hypoid serve`` with its default websocket message limit (4 MiB)."""
    cwd = tmp_path_factory.mktemp("hardening-cwd")
    log = tmp_path_factory.mktemp("hardening-log") / "serve.log"
    with hypoid_server("--check-unused-sessions", "500", "--unused-session-lifetime", "1000",
                       cwd=cwd, log=log) as (base, proc):
        yield {"base": base, "log": log, "proc": proc}


def _open(browser, url):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.add_init_script(RECORD_PUSHES)
    page.goto(url)
    wait_for_spectra(page)
    return page


def _status(base: str) -> dict:
    with urllib.request.urlopen(base + "hypoid/status", timeout=10) as r:
        return json.loads(r.read())


def _query(url: str) -> dict:
    return {k: v[0] for k, v in parse_qs(urlparse(url).query).items()}


def test_the_url_follows_a_drag_by_itself_as_one_whole_state(server, browser):
    page = _open(browser, server["base"] + "?tp=1.5")
    before = spectrum_data(page)
    pushed = page.evaluate("window.__pushed.length")
    drag_tp(page)
    t0 = time.monotonic()
    # no input after the release: only reading the page's own location (page.url would not
    # move until the next Playwright call, see dashboard_browser.page_url)
    url = wait_until(lambda: (u := page_url(page)) and _query(u).get("tp") != "1.5" and u, "the new Tp in the URL", 5)
    latency = time.monotonic() - t0
    urls = page.evaluate("window.__pushed")[pushed:]
    assert urls and url.endswith(urls[-1])  # the page's URL is the last one pushed
    q = _query(url)
    tp = float(q["tp"])
    assert tp > 1.5
    for u in urls:  # every URL pushed names one whole case: never the old load with the new mesh
        assert float(_query(u)["tp"]) == tp
    expected = table_defaults(tp)
    assert {n: json.loads(q[n]) for n in HARMONIC_PARAMS} == expected
    assert len(urls) == 1, urls  # one history entry for one change
    # the link, copied now, opens what the page shows
    after = wait_until(lambda: (d := spectrum_data(page)) and d["value"] != before["value"] and d, "new spectra")
    shared = _open(browser, url)
    assert spectrum_data(shared) == after
    print(f"\nURL updated {latency:.2f} s after the release")
    assert page.errors == [] and shared.errors == []
    shared.close()
    page.close()


def test_url_values_are_shown_as_text(server, browser):
    img, harmonic = "<img src=x onerror=window.__pwned=1>", "[<b>x</b>]"
    page = _open(browser, server["base"] + f"?tp={quote(img)}&k_a={quote(harmonic)}&zeta=0.05")
    alert = page.locator(".alert-warning").first  # its text is in its shadow root (Playwright pierces it)
    text = wait_until(lambda: " ".join(alert.locator("p").all_inner_texts()), "the URL warning")
    assert "not applied" in text and f"tp={img!r}" in text and f"k_a={harmonic!r}" in text
    assert page.evaluate("typeof window.__pwned") == "undefined"
    assert alert.locator("img").count() == 0 and alert.locator("b").count() == 0
    assert page.locator("img[src=x]").count() == 0
    # the valid value applied all the same: the page shows the sweep at ζ 0.05 (and Table 2's mesh)
    assert "zeta" not in text
    same = _open(browser, server["base"] + "?zeta=0.05")
    assert spectrum_data(page) == spectrum_data(same)
    assert page.errors == [] and same.errors == []
    same.close()
    page.close()


def _upload(page, path, previous=None):
    """Choose ``path`` in the table upload; after a refused ``previous`` upload, in the fresh input
    the dashboard puts in its place (the message can arrive before it)."""
    if previous is not None:
        wait_until(lambda: not previous.evaluate("e => e.isConnected"), "a fresh upload input", 30)
    handle = page.locator(".table-upload input[type=file]").first.element_handle()
    handle.set_input_files(str(path))
    return handle


def test_an_oversize_message_closes_only_its_own_connection(server, browser, tmp_path):
    base = server["base"]
    # at the table limit the upload fits (1.33 MB message): refused by the parser, with a message
    page = _open(browser, base)
    near = tmp_path / "near-limit.csv"
    near.write_text("tp,eta\n" + "1.0,0.1\n" * ((MAX_TABLE_BYTES - 7) // 8))
    assert near.stat().st_size <= MAX_TABLE_BYTES
    first = _upload(page, near)
    message = wait_until(lambda: page.locator(".table-alert p").all_inner_texts(), "the table message", 30)[0]
    assert "Mesh table not loaded" in message and "at most" not in message
    # 2.5 MB (a 3.3 MB message) still reaches the dashboard, whose own limit refuses it
    over = tmp_path / "over-limit.csv"
    over.write_bytes(b"x" * 2_500_000)
    second = _upload(page, over, first)
    wait_until(lambda: [t for t in page.locator(".table-alert p").all_inner_texts() if "2500000 bytes" in t],
               "the dashboard's size refusal", 30)
    # 6 MB (8 MB once base64-encoded) is refused from the frame's header; the page is told
    big = tmp_path / "huge.csv"
    big.write_bytes(b"tp,eta\n" + b"1.0,0.1\n" * (6_000_000 // 8))
    _upload(page, big, second)
    toast = wait_until(lambda: [t for t in page.locator(".notyf__message").all_inner_texts() if "lost" in t],
                       "the lost-connection notice", 30)
    assert "Reload the page" in toast[0]
    assert server["proc"].poll() is None
    # the server serves on: a new session opens with data, and the dropped one is discarded
    fresh = _open(browser, base + "?tp=2.2")
    assert fresh.locator(".table-upload").count() == 1 and fresh.errors == []
    page.close()
    wait_until(lambda: _status(base)["sessions"] == 1, "the dropped session to be discarded", 30)
    fresh.close()
    wait_until(lambda: _status(base)["sessions"] == 0, "all sessions discarded", 30)
    log = server["log"].read_text()
    assert "Traceback" not in log and "Error" not in log, log
    assert "<b>" not in log  # nor what visitors put in URLs (the warning test's values)
