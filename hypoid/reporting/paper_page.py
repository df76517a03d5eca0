"""The paper reproduction page: the claims table and Figures 2, 3, 4, 5, 7, 8 and 9, offline.

Layout follows the paper: Fig. 2 (a-e) STD and (f-j) mean per load -- Fig. 3 is the paper's
close-up of Fig. 2 (f-j), so the mean plots open at Fig. 3's range with its band shaded
(zoom out for Fig. 2's view); likewise Fig. 4 (e-h) and Fig. 5 for damping.  Fig. 7 is the
Tp 2.01 STD near the primary resonance with the frequencies of Figs 8 and 9 marked; those show
p(t) and Fd(t) at each of them.  The plots are the dashboard's (:mod:`hypoid.reporting.plots`).
"""
from __future__ import annotations

import html as _html
from pathlib import Path

from hypoid.reporting.offline import OfflineDocument
from hypoid.reporting.paper import CLOSE_UP_LOAD, FIGURE3_BANDS, FIGURE8_UP, FIGURE9_DOWN, Reproduction, reproduce
from hypoid.reporting.case_report import (PAPER_REFERENCE, add_bifurcation_diagram, history_plots, provenance_rows,
                                          spectrum_figure)

GRID_HEIGHT = 300
LETTERS = "abcdefghijklmnop"


def _spectrum(study, var: str, title: str, band=None, xlim=None, marks=None, x_range=None, tag: str = ""):
    """A study's spectrum; ``band`` shades the paper's range and opens the y axis on it (widened to
    every computed point), ``xlim`` opens a close-up, ``marks`` draws vertical lines."""
    from bokeh.models import BoxAnnotation, Range1d, Span

    fig = spectrum_figure(study.result, study.jumps, var, x_range=x_range, height=GRID_HEIGHT,
                          name_suffix=f"-{tag or 'fig'}-tp{study.tp:g}-zeta{study.zeta:g}")
    fig.title.text = title
    if band is not None:
        fig.add_layout(BoxAnnotation(bottom=band[0], top=band[1], fill_color="#1f4e79", fill_alpha=0.08,
                                     line_alpha=0))
        values = study.result.dataset[var].values
        lo, hi = min(band[0], float(values.min())), max(band[1], float(values.max()))
        pad = 0.03 * (hi - lo)
        fig.y_range = Range1d(lo - pad, hi + pad)
    if xlim is not None:
        fig.x_range = Range1d(*xlim)
    for x in marks or ():
        fig.add_layout(Span(location=x, dimension="height", line_color="#6a1b9a", line_dash="dotted",
                            line_width=1))
    return fig


def claims_table(doc: OfflineDocument, rep: Reproduction) -> None:
    rows = [[i, c.figure, c.claim, c.paper, c.computed,
             ("agrees", "ok verdict") if c.agrees else ("does not agree", "bad verdict")]
            for i, c in enumerate(rep.claims, start=1)]
    doc.table(["#", "figure", "claim", "what the paper says", "what hypoid computes", "verdict"], rows,
              caption="The paper's claims (docs/model.md, \"The paper's claims\") against this run",
              css="claims")


def _study_figures(doc, studies: dict, label, fig_std: str, fig_mean: str, bands=None) -> None:
    doc.heading(f"Figure {fig_std}: dynamic mesh force (STD)", anchor=f"fig{fig_std[0]}")
    stds = [_spectrum(s, "fd_std", f"Fig. {fig_std[0]}({LETTERS[i]}) {label(k)}: Fd STD", tag=f"fig{fig_std[0]}")
            for i, (k, s) in enumerate(studies.items())]
    doc.plots(stds, ncols=2)
    doc.heading(f"Figure {fig_mean}: mean mesh force", anchor=f"fig{fig_mean[-1]}")
    n = len(studies)
    # each mean plot shares its STD plot's frequency axis
    doc.plots([_spectrum(s, "fd_mean", f"Fig. {fig_mean[0]}({LETTERS[n + i]}) {label(k)}: Fd mean",
                         band=bands.get(k) if bands else _default_band(s), x_range=std.x_range,
                         tag=f"fig{fig_std[0]}")
               for i, ((k, s), std) in enumerate(zip(studies.items(), stds))], ncols=2)


def _default_band(study):
    """Damping study: Fig. 5 shares Fig. 3's Tp 2.01 band."""
    return FIGURE3_BANDS.get(round(study.tp, 2))


def _time_domain(doc, rep: Reproduction, fig: str, branch: str, expected: dict, sims: dict) -> None:
    doc.heading(f"Figure {fig}: time histories sweeping {branch} (Tp {CLOSE_UP_LOAD}, ζ 0.04)", anchor=f"fig{fig}")
    doc.text(f"Each row: p(t) with the backlash zone shaded, and Fd(t). The orbit is the {branch} "
             f"sweep's steady response (started from that sweep point's end state).", css="note")
    n = len(expected)
    objs = []
    for i, (w, paper) in enumerate(expected.items()):
        sim = sims[w]
        ok = sim.impact.name == paper
        prefix = (f"Fig. {fig}({LETTERS[i]}, {LETTERS[n + i]}) ω {w:.2f}: {sim.impact.name} "
                  f"(paper {paper}{'' if ok else ', DIFFERS'}), ")
        objs += history_plots(sim, prefix, phase=False, height=220)
    doc.plots(objs, ncols=2)


def render(rep: Reproduction, path=None) -> str:
    """The page for a finished :class:`Reproduction` (also written to ``path``)."""
    n_ok = sum(c.agrees for c in rep.claims)
    title = "hypoid: reproduction of Wang & Lim (2011)"
    doc = OfflineDocument(title)
    doc.heading(title, level=1)
    doc.text(PAPER_REFERENCE, css="note")
    verdict = (f"{n_ok} of {len(rep.claims)} claims reproduced"
               + ("." if n_ok == len(rep.claims) else
                  f"; {len(rep.claims) - n_ok} NOT: " + ", ".join(c.ident for c in rep.claims if not c.agrees)))
    doc.raw(f'<p class="verdict">{_html.escape(verdict)} Computed in {rep.seconds:.1f} s '
            f"(8 sweeps up and down over {rep.frequencies.size} frequencies, jumps located, 11 time "
            f"histories).</p>")
    doc.heading("Claims", anchor="claims")
    claims_table(doc, rep)
    doc.text("Plots: the dashboard's spectra (up: solid, ● ; down: dotted, ▲ ; markers coloured by impact type; "
             "dashed: Fs; orange: hysteresis and located jumps). The paper marks no impact ∗, single-sided •, "
             "double-sided +. Mean plots open at the paper's close-up range (Figs 3 and 5) with its band "
             "shaded; scroll to zoom out to Fig. 2/4's view.", css="note")

    _study_figures(doc, rep.loads, lambda tp: f"Tp {tp}", "2 (a–e)", "2 (f–j) and Figure 3",
                   bands=FIGURE3_BANDS)
    _study_figures(doc, rep.damping, lambda z: f"ζ {z}", "4 (a–d)", "4 (e–h) and Figure 5")

    doc.heading(f"Figure 7: Fd STD at Tp {CLOSE_UP_LOAD} near the primary resonance", anchor="fig7")
    doc.text("Dotted purple lines: the frequencies of Figures 8 and 9.", css="note")
    doc.plot(_spectrum(rep.loads[CLOSE_UP_LOAD], "fd_std", f"Fig. 7: Tp {CLOSE_UP_LOAD}, ζ 0.04, Fd STD",
                       xlim=(0.75, 1.25), tag="fig7", marks=sorted(set(FIGURE8_UP) | set(FIGURE9_DOWN))))
    _time_domain(doc, rep, "8", "up", FIGURE8_UP, rep.up)
    _time_domain(doc, rep, "9", "down", FIGURE9_DOWN, rep.down)

    # beyond the paper: the loads whose sweeps leave period 1 (period doubling, other motion)
    doc.heading("Beyond the paper: bifurcation diagrams", anchor="bifurcation")
    for tp, study in rep.loads.items():
        ds = study.result.dataset
        if "sample_p" in ds and bool(((ds["period"] != 1) | (ds["motion"] != 1)).any()):
            add_bifurcation_diagram(doc, study.result, title=f"Tp {tp}: ", name_suffix=f"-tp{tp:g}")

    from hypoid.reporting.boundary import add_exact_section

    add_exact_section(doc, [(s.result.case, s.jumps) for s in [*rep.loads.values(), *rep.damping.values()]])

    doc.heading("Provenance", anchor="provenance")
    any_study = next(iter(rep.loads.values()))
    doc.table(["item", "value"], provenance_rows(rep.settings, rep.frequencies, any_study.result.directions,
                                                 rep.seconds))
    doc.data("hypoid-claims", [c.to_dict() for c in rep.claims])
    doc.data("hypoid-paper", {
        "loads": {str(tp): s.result.summary() for tp, s in rep.loads.items()},
        "damping": {str(z): s.result.summary() for z, s in rep.damping.items()},
        "jumps": {f"{s.tp}-{s.zeta}": s.jumps.to_dict() for s in [*rep.loads.values(), *rep.damping.values()]},
        "seconds": rep.seconds, "frequency_points": int(rep.frequencies.size)})
    page = doc.render()
    if path is not None:
        Path(path).write_text(page, encoding="utf-8")
    return page


__all__ = ["render"]


def paper_report(rep: Reproduction | None = None, path=None, **kw) -> str:
    """The paper reproduction as offline HTML (runs :func:`reproduce` with ``kw`` if needed)."""
    return render(rep if rep is not None else reproduce(**kw), path=path)
