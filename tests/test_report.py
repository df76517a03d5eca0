"""Offline HTML reports: self-contained (no outside reference), complete, a bounded size, rendered
by headless Chromium from file:// with no console error and no request; the paper reproduction's
claims computed and all reproduced; the ``hypoid report`` command."""
from __future__ import annotations

import dataclasses
import json
import shutil
from datetime import datetime, timezone
from types import SimpleNamespace

import pytest

import hypoid
from helpers import assert_self_contained, embedded_json, observed_page, paper_jumps, paper_sweep, parse, roots
from hypoid import ImpactType
from hypoid.cli import main
from hypoid.analysis.jumps import find_jumps
from hypoid.reporting.offline import OfflineDocument, Reference, find_references
from hypoid.reporting.paper import (DAMPING_RATIOS, FIGURE3_BANDS, FIGURE8_UP, FIGURE9_DOWN, PAPER_LOADS, evaluate_claims,
                          reproduce)
from hypoid.reporting.paper_page import render as render_paper
from hypoid.reporting.case_report import case_report

MB = 1e6
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]


@pytest.fixture(scope="module")
def default_report(tmp_path_factory):
    """The case report of the default case (Tp 2.01, zeta 0.04), as the dashboard would export it."""
    result, jumps = paper_sweep(2.01), paper_jumps(2.01)  # the sweep and its find_jumps (shared)
    path = tmp_path_factory.mktemp("report") / "case.html"
    page = case_report(result=result, jumps=jumps, path=path)
    return SimpleNamespace(page=page, path=path, result=result, jumps=jumps)


@pytest.fixture(scope="module")
def reproduction():
    """The full paper reproduction (both studies on the paper's grid, jumps located), run once."""
    return reproduce()


@pytest.fixture(scope="module")
def paper_report(reproduction, tmp_path_factory):
    """The paper reproduction page, as ``hypoid report --paper`` writes it."""
    path = tmp_path_factory.mktemp("paper") / "paper.html"
    page = render_paper(reproduction, path=path)
    return SimpleNamespace(page=page, path=path, claims=embedded_json(page, "hypoid-claims"))


# -- the reference checker itself -----------------------------------------------------------------
def test_find_references_flags_absolute_and_relative_urls_but_not_inline_ones():
    page = """<html><head><link rel="stylesheet" href="https://cdn.example.org/a.css">
    <link rel="icon" href="data:,"><script src="static/extensions/x.js"></script>
    <style>@import "b.css"; .x { background: url(img/y.png) } .z { background: url(data:image/png;base64,AA) }</style>
    <script>var s = "https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-svg.js";</script></head>
    <body><a href="#top">top</a><img src="data:image/png;base64,AA"><div style="background:url('//h/z.png')"></div>
    <iframe src="other.html"></iframe></body></html>"""
    assert find_references(page) == [
        Reference("link", "href", "https://cdn.example.org/a.css"),
        Reference("script", "src", "static/extensions/x.js"),
        Reference("style", "css url", "b.css"), Reference("style", "css url", "img/y.png"),
        Reference("div", "css url", "//h/z.png"), Reference("iframe", "src", "other.html")]


def test_offline_document_refuses_models_of_bokeh_extensions():
    """A Panel model's code is not in Bokeh's inline bundle: the page would have to link it."""
    from panel.models import HTML

    doc = OfflineDocument("x")
    doc.plot(HTML(text="<b>hi</b>"))
    with pytest.raises(RuntimeError, match="panel"):
        doc.render()


# -- the case report ----------------------------------------------------------------------------
def test_case_report_is_self_contained_with_bokeh_inline(default_report):
    page = default_report.page
    assert_self_contained(page)
    assert "Bokeh" in page and 'type="text/javascript"' in page
    assert default_report.path.read_text(encoding="utf-8") == page


def test_case_report_size_is_a_few_mb(default_report):
    size = len(default_report.page.encode("utf-8"))
    # BokehJS inline is ~1.5 MB; the default case's plots add ~0.4 MB
    assert 1.2 * MB < size < 4 * MB, size / MB


def test_case_report_contents_match_the_analysis(default_report):
    page, result, jumps = default_report.page, default_report.result, default_report.jumps
    data = embedded_json(page, "hypoid-report")
    assert data["jumps"] == json.loads(json.dumps(jumps.to_dict()))
    assert data["case"] == result.case.to_dict() and data["settings"] == result.settings.to_dict()
    rows = parse(page).rows
    cells = {r[0]: r[1:] for r in rows if r}
    # parameters
    assert cells["Tp (dimensionless pinion torque)"] == ["2.0100"]
    assert cells["Fs = (1 + η) Tp (mean mesh force)"] == [f"{result.fs:.4f}"]
    assert [r[:3] for r in rows if r and r[0] == "k"] == [["k", "1", "0.0530"]]
    # boundary verdict and jumps (located frequencies, kinds, amplitudes)
    assert cells["max Fd STD / Fs"] == [f"{jumps.max_std_over_fs:.3f}"]
    assert cells["criterion agrees with the jumps found"] == ["yes"]
    jump_rows = [r for r in rows if r and r[0] in ("up", "down") and len(r) == 6]
    assert [(r[0], float(r[1]), r[3]) for r in jump_rows] == [(j.branch, round(j.w_located, 4), j.kind)
                                                              for j in jumps.jumps]
    assert jump_rows[0][4] == f"{jumps.jumps[0].std_before:.4f} → {jumps.jumps[0].std_after:.4f}"
    # one time history + phase plane (+ Fd) per impact type present
    present = {ImpactType(int(c)).name for c in set(result.dataset["impact"].values.ravel())}
    assert {r["type"] for r in data["representatives"]} == present == {"N1", "S1", "D"}
    assert roots(page) == 3 + 3 * len(present)  # spectra, bifurcation diagram, the gallery
    for t in present:
        assert f"<h3>{t}: {ImpactType[t].family}</h3>" in page
    # provenance
    assert cells["hypoid version"] == [hypoid.__version__]
    assert cells["solver: method"] == ["rk4"] and cells["solver: steps_per_period"] == ["256"]
    assert cells["created (UTC)"][0].startswith(datetime.now(timezone.utc).strftime("%Y-%m-%d"))
    assert cells["frequency grid"] == ["0.1 … 2.5, 241 points, step 0.01"]


def test_case_report_from_a_case_runs_the_sweep_it_describes():
    case = hypoid.LoadCase.from_table(3.27, zeta=0.05)
    w = hypoid.frequency_grid(0.5, 1.5, 0.05)
    page = case_report(case, w, hypoid.SolverSettings(steps_per_period=128), direction="up")
    data = embedded_json(page, "hypoid-report")
    assert data["case"]["tp"] == 3.27 and data["case"]["zeta"] == 0.05
    assert data["settings"]["steps_per_period"] == 128
    assert data["frequency"] == {"min": 0.5, "max": 1.5, "points": 21}
    assert data["jumps"]["jumps"] == [] and "No jump in this sweep." in page
    assert data["impact_counts"]["up"]["N1"] == 21 and roots(page) == 3 + 3
    with pytest.raises(hypoid.ValidationError):
        case_report("not a case")


def test_report_file_for_the_dashboard_export_reuses_the_given_analysis():
    """What an "Export report" button downloads: the same page, from the dashboard's own sweep
    and jump analysis (a hand-made analysis with no jumps shows through, so it was not recomputed)."""
    import io

    from hypoid.reporting.case_report import report_file, report_filename

    result = hypoid.sweep(hypoid.LoadCase.from_table(2.81), hypoid.frequency_grid(0.8, 1.2, 0.05))
    jumps = find_jumps(result, refine=False)
    jumps.criterion_agrees = False  # marker: the report must show this object, not a fresh analysis
    f = report_file(result, jumps)
    assert isinstance(f, io.BytesIO)
    page = f.getvalue().decode("utf-8")
    assert_self_contained(page)
    assert embedded_json(page, "hypoid-report")["criterion_agrees"] is False
    assert "does NOT agree" in page
    assert report_filename(result) == "hypoid_report_tp2.81_zeta0.04.html"


# -- in a browser -------------------------------------------------------------------------------
def open_offline(path, expect_roots: int, drag: bool = False, timeout_ms: int = 60000) -> dict:
    """Open ``path`` from file:// in headless Chromium; what it requested, logged and drew."""
    pw = pytest.importorskip("playwright.sync_api")
    exe = shutil.which("chromium") or "/usr/bin/chromium"
    with pw.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        try:
            page = observed_page(browser)
            page.goto(path.as_uri())
            # every root rendered: a view in Bokeh's index with a drawn canvas
            page.wait_for_function(
                """(n) => window.Bokeh && Bokeh.documents.length === 1 && Bokeh.documents[0].roots().length === n
                   && Bokeh.documents[0].roots().every(r => { const v = Bokeh.index.find_one(r);
                                                               return v && v.canvas_view; })""",
                arg=expect_roots, timeout=timeout_ms)
            page.wait_for_timeout(500)
            info = page.evaluate("""() => {
                let canvases = 0;
                const walk = (r) => { for (const e of r.querySelectorAll('*')) {
                    if (e.tagName === 'CANVAS' && e.width > 0 && e.height > 0) canvases++;
                    if (e.shadowRoot) walk(e.shadowRoot); } };
                walk(document);
                const doc = Bokeh.documents[0];
                const tools = doc.roots().map(r => (r.toolbar ? r.toolbar.tools : []).map(t => t.type));
                return {roots: doc.roots().length, canvases, tools};
            }""")
            info.update(errors=page.errors, requests=page.requests, zoom=_drag_spectrum(page) if drag else None)
            return info
        finally:
            browser.close()


def _drag_spectrum(page):
    """Drag the STD spectrum left by 200 px; its frequency range and the mean's (shared) before/after."""
    js_range = """() => { const d = Bokeh.documents[0];
        const f = d.get_model_by_name('spectrum-fd_std'), g = d.get_model_by_name('spectrum-fd_mean');
        if (!f) return null;
        return [f.x_range.start, f.x_range.end, g ? g.x_range.start : null]; }"""
    before = page.evaluate(js_range)
    if before is None:
        return None
    page.locator(".plot").first.scroll_into_view_if_needed()
    page.wait_for_timeout(200)
    box = page.evaluate("""() => { const f = Bokeh.documents[0].get_model_by_name('spectrum-fd_std');
        const v = Bokeh.index.find_one(f); const r = v.canvas_view.el.getBoundingClientRect();
        return [r.left + v.frame.bbox.hcenter, r.top + v.frame.bbox.vcenter]; }""")
    page.mouse.move(box[0], box[1])
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(box[0] - 20 * k, box[1])
    page.mouse.up()
    page.wait_for_timeout(300)
    return before, page.evaluate(js_range)


def _check_offline_render(info, n_roots):
    assert info["errors"] == []
    assert info["requests"] and all(u.startswith(("file://", "data:")) for u in info["requests"]), info["requests"]
    assert info["roots"] == n_roots
    assert info["canvases"] >= 2 * n_roots  # each Bokeh plot draws two canvases


@pytest.mark.ui
def test_case_report_renders_offline_in_chromium_and_is_interactive(default_report):
    n = roots(default_report.page)
    info = open_offline(default_report.path, n, drag=True)
    _check_offline_render(info, n)
    assert all("PanTool" in t for t in info["tools"])
    assert sum("HoverTool" in t for t in info["tools"]) >= 2  # the spectra's markers
    (s0, e0, m0), (s1, e1, m1) = info["zoom"]
    assert s1 > s0 + 0.05 and e1 - s1 == pytest.approx(e0 - s0, rel=1e-6)  # panned right in ω
    assert m1 == s1  # the mean spectrum shares the frequency axis


# -- the paper reproduction -------------------------------------------------------------------------
@pytest.mark.slow
def test_paper_report_is_self_contained_and_has_every_figure(paper_report):
    page = paper_report.page
    assert_self_contained(page)
    assert len(page.encode("utf-8")) < 6 * MB
    for fig in ("Figure 2 (a–e)", "Figure 2 (f–j) and Figure 3", "Figure 4 (a–d)", "Figure 4 (e–h) and Figure 5",
                "Figure 7", "Figure 8", "Figure 9"):
        assert f">{fig}" in page, fig
    # 5 loads and 4 damping ratios x (STD, mean), Fig. 7, 11 time points x (p, Fd), and a
    # bifurcation diagram per load whose sweep leaves period 1 (Tp 0.99 at least)
    diagrams = page.count('id="bifurcation-tp')
    assert diagrams >= 1 and 'id="bifurcation-tp0.99"' in page
    assert roots(page) == 2 * 5 + 2 * 4 + 1 + 2 * 11 + diagrams


@pytest.mark.slow
def test_paper_report_claims_table_shows_every_claim_reproduced(paper_report):
    claims = paper_report.claims
    rows = [r for r in parse(paper_report.page).rows if len(r) == 6 and r[0].isdigit()]
    assert len(rows) == len(claims) >= 40
    assert [r[5] for r in rows] == ["agrees"] * len(claims)
    assert all(c["agrees"] for c in claims)
    assert f"{len(claims)} of {len(claims)} claims reproduced." in paper_report.page


@pytest.mark.slow
def test_paper_claims_computed_values(paper_report):
    """The numbers behind the verdicts, checked here against the paper's statements."""
    c = {x["id"]: x["values"] for x in paper_report.claims}
    # Fig. 3: mean bands; at Tp 0.99 the mean dips below the plotted axis only at D impacts
    for tp in PAPER_LOADS:
        v = c[f"mean-band-{tp}"]
        lo, hi = FIGURE3_BANDS[tp]
        assert v["mean_max"] <= hi * 1.001
        if tp == 0.99:
            assert v["outside_all_double_sided"] and v["type_of_min"] == "D"
            assert v["mean_min"] < lo and v["max_departure"] < 0.10
        else:
            assert v["mean_min"] >= lo * 0.999 and v["points_outside"] == 0
    assert max(c["mean-contact"]["max_departure_n1"].values()) < 0.01
    assert max(c["mean-identity"]["identity_error"].values()) < 1e-6
    # jumps per load
    n = {tp: c[f"jumps-{tp}"]["n_jumps"] for tp in PAPER_LOADS}
    assert n[0.99] >= 3 and n[1.37] == 2 and n[2.01] == 1 and n[2.81] == n[3.27] == 0
    for branch in ("up", "down"):
        kinds = [k for k, _ in sorted(c["jumps-1.37"]["jumps"][branch], key=lambda kw: kw[1])]
        assert kinds == ["softening", "hardening"]
        assert [k for k, _ in c["jumps-2.01"]["jumps"][branch]] == ["softening"]
    # impact kinds per load
    imp = {tp: c[f"impacts-{tp}"] for tp in PAPER_LOADS}
    assert imp[0.99]["counts"]["D"] > 0 and imp[0.99]["counts"]["S1"] > 0
    assert imp[0.99]["impacting"] > imp[1.37]["impacting"] > imp[2.01]["impacting"] > imp[2.81]["impacting"] > 0
    assert 0.8 < imp[2.01]["span"][0] and imp[2.01]["span"][1] < 1.2
    assert imp[2.81]["counts"]["D"] == 0 and imp[3.27]["impacting"] == 0
    # boundary: a jump iff STD > Fs, in all eight cases
    bounds = [v for k, v in c.items() if k.startswith("boundary-")]
    assert len(bounds) == 8
    assert all(v["criterion_jump"] == (v["n_jumps"] > 0) for v in bounds)
    assert {(v["tp"], v["zeta"]) for v in bounds if v["n_jumps"]} == {(0.99, 0.04), (1.37, 0.04), (2.01, 0.04),
                                                                      (2.01, 0.01), (2.01, 0.02)}
    # damping study
    z = [str(x) for x in DAMPING_RATIOS]
    std = [c["damping-std"]["max_std"][k] for k in z]
    assert all(a > b for a, b in zip(std, std[1:]))
    nj = [c["damping-jumps"]["n_jumps"][k] for k in z]
    assert nj[-1] == 0 < nj[0] and all(a >= b for a, b in zip(nj, nj[1:]))
    ni = [c["damping-impacts"]["impacting"][k] for k in z]
    assert all(a >= b for a, b in zip(ni, ni[1:])) and ni[-1] < ni[0]
    assert c["damping-mean"]["max_median_departure"] < 1e-3
    # Figs 8 and 9: the 11 time-domain points, by the sweep and by the time history shown
    for fig, branch, expected in (("8", "up", FIGURE8_UP), ("9", "down", FIGURE9_DOWN)):
        for w, t in expected.items():
            v = c[f"fig{fig}-{w:.2f}"]
            assert (v["branch"], v["sweep"], v["history"]) == (branch, t, t)


@pytest.mark.slow
def test_paper_claims_fail_on_results_that_contradict_the_paper(reproduction):
    """The verdicts are computed: the same rules on the wrong runs (loads swapped light <-> heavy,
    damping ratios reversed) reject the claims those runs contradict."""
    swapped = dataclasses.replace(reproduction,
                                  loads=dict(zip(PAPER_LOADS, [reproduction.loads[t] for t in PAPER_LOADS[::-1]])),
                                  damping=dict(zip(DAMPING_RATIOS,
                                                   [reproduction.damping[z] for z in DAMPING_RATIOS[::-1]])))
    verdict = {c.ident: c.agrees for c in evaluate_claims(swapped)}
    for ident in ("jumps-0.99", "jumps-1.37", "jumps-2.81", "jumps-3.27", "impacts-0.99", "impacts-3.27",
                  "mean-band-0.99", "mean-band-3.27", "mean-variation-load", "damping-std", "damping-jumps",
                  "damping-impacts", "damping-mean-variation"):
        assert verdict[ident] is False, ident
    # what does not depend on which run is which still holds
    assert verdict["jumps-2.01"] and verdict["mean-contact"] and verdict["damping-mean"]
    assert all(v for k, v in verdict.items() if k.startswith(("boundary-", "fig8-", "fig9-")))


@pytest.mark.slow
@pytest.mark.ui
def test_paper_report_renders_offline_in_chromium(paper_report):
    n = roots(paper_report.page)
    info = open_offline(paper_report.path, n)
    _check_offline_render(info, n)


# -- the command ----------------------------------------------------------------------------------
def test_cli_report_writes_a_case_report(tmp_path, capsys):
    out = tmp_path / "r.html"
    rc = main(["report", "--load", "1.37", "--zeta", "0.05", "--w-min", "0.7", "--w-max", "1.2",
               "--w-step", "0.02", "--steps-per-period", "128", "--output", str(out)])
    assert rc == 0
    page = out.read_text(encoding="utf-8")
    assert_self_contained(page)
    data = embedded_json(page, "hypoid-report")
    assert (data["case"]["tp"], data["case"]["zeta"]) == (1.37, 0.05)
    assert data["settings"]["steps_per_period"] == 128 and data["frequency"]["points"] == 26
    assert "hypoid report --load 1.37 --zeta 0.05" in page
    assert "case report Tp 1.37" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_report_paper_writes_the_reproduction(tmp_path, capsys):
    """``--paper`` on a coarse grid (fast): the page and its summary line agree; on this grid
    some claims need not hold, and the summary says how many do."""
    out = tmp_path / "p.html"
    assert main(["report", "--paper", "--w-min", "0.8", "--w-max", "1.2", "--w-step", "0.05",
                 "--output", str(out)]) == 0
    page = out.read_text(encoding="utf-8")
    assert_self_contained(page)
    claims = embedded_json(page, "hypoid-claims")
    ok = sum(c["agrees"] for c in claims)
    assert f"{ok} of {len(claims)} claims reproduced" in capsys.readouterr().err
    assert embedded_json(page, "hypoid-paper")["frequency_points"] == 9
    rows = [r for r in parse(page).rows if len(r) == 6 and r[0].isdigit()]
    assert [r[5] == "agrees" for r in rows] == [c["agrees"] for c in claims]


@pytest.mark.parametrize("argv, message", [
    (["report", "--output", "x.html"], "--load is required"),
    (["report", "--load", "2.01", "--output", "x.txt"], "expected an .html file"),
    (["report", "--paper", "--load", "2.01", "--output", "x.html"], "drop --load"),
    (["report", "--load", "2.01", "--output", "/nonexistent/dir/x.html"], "does not exist"),
    (["report", "--load", "9", "--output", "x.html"], "tp"),
    (["report", "--load", "2.01", "--w-step", "-1", "--output", "x.html"], "step"),
])
def test_cli_report_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "x.html").exists()
