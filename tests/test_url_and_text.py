"""What users type reaches the page as text, and the URL is one whole state (issue #9).

No browser here: the Markdown the panes get is rendered with Panel's own parser and checked for
tags; the URL sync runs against a server-less ``Location`` (tests/test_serve_hardening.py
drives both through a real ``hypoid serve`` and Chromium).
"""
from __future__ import annotations

import html
import json
import re
import urllib.parse

import panel as pn
import pytest
from panel.io.location import Location

import hypoid
from hypoid.components.dashboard import URL_PARAMS
from hypoid.components.parameters import SweepParameters, table_defaults
from hypoid.components.text import literal, markdown_literal, quoted
from hypoid.components.units_controls import DisplaySettings
from hypoid.components.url import UrlState
from hypoid.cli.options import UsageError
from hypoid.components.serve import DEFAULT_MAX_MESSAGE, MIN_MAX_MESSAGE, _bytes

NASTY = ["<img src=x onerror=window.__pwned=1>", "[<b>x</b>]", "<script>alert(1)</script>",
         "a\n\n    <b>indented</b>", "**bold** _it_ `code` [link](javascript:alert(1))", "| a | b |\n|---|---|",
         "&lt;b&gt; &amp;", "# heading\n- item\n1. item", "$x$ :smile: \\<b>"]


def _render(markdown: str) -> str:
    return pn.pane.Markdown(markdown)._transform_object(markdown)["object"]


@pytest.mark.parametrize("text", NASTY)
def test_markdown_literal_renders_the_text_itself(text):
    page_html = html.unescape(_render(markdown_literal(text)))  # what the browser puts in the pane
    m = re.fullmatch(r"<p>([^<]*)</p>\s*", page_html)
    assert m, page_html  # one paragraph, no element in it
    assert html.unescape(m.group(1)) == " ".join(text.split())  # the same characters, spaces collapsed


def test_quoted_cuts_long_values():
    assert quoted("abc") == "'abc'"
    long = quoted("x" * 10_000)
    assert len(long) == 80 and long.endswith("…")


def test_error_alerts_escape_what_they_echo():
    from hypoid.components.dashboard import Dashboard

    d = Dashboard(sync_url=False)
    d.runner.error = "Invalid input — k: <img src=x onerror=1>"
    assert "\\<img" in d.alert.object and "<img" not in d.alert.object.replace("\\<img", "")
    d.spectra.orbits.status = "<b>x</b>"
    assert d.spectra.orbits_status.object == markdown_literal("<b>x</b>") == r"\<b\>x\<\/b\>"
    bound = literal(d.runner.param.error)
    assert bound() == markdown_literal(d.runner.error)


def _query(search: str) -> dict:
    return dict(urllib.parse.parse_qsl(search.lstrip("?")))


def test_one_bad_url_value_blocks_no_other_and_half_applies_nothing():
    """``?tp=1.5&zeta=abc``: Panel's sync set tp and then failed on zeta, so tp stayed 1.5 with
    Tp 2.01's harmonics (its watchers never ran) while the page said tp was not applied."""
    loc = Location(search="?tp=1.5&zeta=abc&k_a=[<b>x</b>]&foo=bar")
    errors, p = [], SweepParameters()
    UrlState(loc, on_error=errors.append).sync(p, URL_PARAMS)
    assert errors == [{"k_a": "[<b>x</b>]", "zeta": "abc"}]  # a malformed list is reported, not dropped
    assert p.tp == 1.5 and p.zeta == 0.04
    assert p.k_a == table_defaults(1.5)["k_a"]  # the load came with its own harmonics
    q = _query(loc.search)
    assert q["tp"] == "1.5" and q["zeta"] == "0.04" and q["foo"] == "bar"  # bad values replaced, others kept


def test_url_values_of_the_wrong_kind_are_refused_when_read():
    """A list of non-numbers used to pass the List parameter and crash the run key (float('x'))."""
    loc = Location(search='?k_a=["x"]&e_phi=[null]&tp=9&method=<b>&w_min=0.5')
    errors, p = [], SweepParameters()
    UrlState(loc, on_error=errors.append).sync(p, URL_PARAMS)
    assert errors == [{"k_a": ["x"], "e_phi": [None], "tp": 9, "method": "<b>"}]
    assert p.w_min == 0.5 and p.tp == 2.01
    p.key()  # builds


def test_harmonics_given_with_the_load_are_kept():
    loc = Location(search="?tp=1.5&k_a=[0.07]")
    p = SweepParameters()
    UrlState(loc).sync(p, URL_PARAMS)
    assert p.tp == 1.5 and p.k_a == [0.07] and p.e_a == table_defaults(1.5)["e_a"]


def test_a_change_and_what_it_sets_off_are_written_as_one_url():
    """Moving the load resets the harmonics inside the load's own event: Panel wrote the harmonics
    first, next to the old load (a URL naming another case), then the load (two history entries)."""
    loc = Location(search="?tp=2.01")
    p = SweepParameters()
    UrlState(loc).sync(p, URL_PARAMS)
    written = []
    loc.param.watch(lambda e: written.append(e.new), "search")
    p.tp = 1.88
    assert len(written) == 1
    q = _query(written[0])
    assert float(q["tp"]) == 1.88
    for name, values in table_defaults(1.88).items():
        assert json.loads(q[name]) == values
    p.param.update(w_min=0.5, w_max=1.5)
    assert len(written) == 2 and (_query(written[1])["w_min"], _query(written[1])["w_max"]) == ("0.5", "1.5")


def test_the_pair_values_are_checked_one_by_one():
    loc = Location(search="?units=physical&kmm=3e8&ip=-1&backlash=<i>")
    display, errors = DisplaySettings(), []
    display.sync_url(UrlState(loc, on_error=errors.append))
    assert display.units == "physical" and display.pair.kmm == 3e8 and display.pair.ip == 0.002
    assert errors == [{"ip": -1.0, "backlash": "<i>"}]


@pytest.mark.parametrize(("text", "value"), [("4194304", 4194304), ("4MiB", 4 * 2**20), ("4MB", 4_000_000),
                                             ("2.5 MB", 2_500_000), ("3000kB", 3_000_000)])
def test_max_message_size_reads_bytes_and_units(text, value):
    assert _bytes("--max-message-size", text) == value


@pytest.mark.parametrize("text", ["lots", "4GB", "-4MB", "1MB", str(2**31)])
def test_max_message_size_refuses_what_would_break_uploads_or_is_not_a_size(text):
    with pytest.raises(UsageError, match="--max-message-size"):
        _bytes("--max-message-size", text)


def test_the_default_limit_lets_a_full_size_table_through():
    # the upload travels base64-encoded inside a JSON patch: 4/3 of the file, plus a few hundred bytes
    assert MIN_MAX_MESSAGE > hypoid.model.tables.MAX_TABLE_BYTES * 4 / 3 + 10_000
    assert DEFAULT_MAX_MESSAGE >= MIN_MAX_MESSAGE
