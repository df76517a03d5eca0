"""Report sections on the exact boundary (issue #16): Tp_g, Tp* and the STD > Fs rule beside them.

Shared by the case report (:func:`hypoid.reporting.case_report.case_report`) and the paper report
(:mod:`hypoid.paper_report`); the numbers come from :func:`hypoid.analysis.exact_boundary.exact_margins`
(the shipped Table 2 series, interpolated in zeta), so a report costs no extra continuation.
"""
from __future__ import annotations

import math

from hypoid.analysis.exact_boundary import exact_margins, margin_text


def _f(x, digits=4):
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def boundary_rows(items) -> list[list]:
    """One row per ``(case, jumps)``: the rule, the sweep, the exact curves and the margin."""
    rows = []
    for case, jumps in items:
        m = exact_margins(case)
        ratio = jumps.max_std_over_fs
        rule = "jump" if jumps.criterion_jump else "linear"
        found = f"{len(jumps.jumps)} jump(s)" if jumps.jumps else "no jump"
        if m is None or not math.isfinite(m["tp_star"]):
            exact, margin = "n/a", "n/a"
        else:
            exact = "jumps" if case.tp < m["tp_star"] else (
                "linear" if math.isfinite(m["tp_grazing"]) and case.tp >= m["tp_grazing"] else "impacts, no jump")
            margin = f"{100.0 * (case.tp - m['tp_star']) / m['tp_star']:+.1f} %"
        agrees = "n/a" if exact == "n/a" else ("yes" if (rule == "jump") == (exact == "jumps") else "NO")
        rows.append([f"{case.tp:g}", f"{case.zeta:g}", f"{ratio:.3f}", rule, found,
                     _f(m["tp_star"] if m else None), _f(m["w_cusp"] if m else None),
                     _f(m["tp_grazing"] if m else None), _f(m["tp_back_grazing"] if m else None), exact, margin,
                     agrees])
    return rows


HEADERS = ["Tp", "ζ", "max STD / Fs", "STD > Fs rule", "sweep", "Tp*", "ω_cusp", "Tp_g", "Tp_b", "exact",
           "Tp vs Tp*", "rule agrees"]
NOTE = ("Exact boundary: Tp_g is the grazing load (above it the contact orbit keeps p ≥ 1 at every "
        "frequency: linear response); Tp* is the cusp where the two folds of the hysteresis loop meet "
        "(below it the sweeps jump, above it they do not); Tp_b is the top of the back-side grazing curve "
        "(below it the resonant orbit reaches p = -1: double-sided impacts, rattle on both flanks; above it "
        "no orbit does). All are curves of the RK4 period map "
        "(hypoid boundary), not sweep estimates; the STD > Fs rule is shown beside them.")


def add_exact_section(doc, items, anchor: str = "exact-boundary") -> None:
    """Heading, margin sentence (one case) and the table of :func:`boundary_rows`."""
    items = list(items)
    doc.heading("Exact boundary: grazing load and cusp", anchor=anchor)
    doc.text(NOTE, css="note")
    if len(items) == 1:
        m = exact_margins(items[0][0])
        if m is not None:
            text = margin_text(m["tp"], m["tp_star"], m["tp_grazing"], m["w_cusp"], m["w_grazing"],
                               back=m["tp_back_grazing"], w_back=m["w_back_grazing"])
            # the first letter only (str.capitalize lowered "Tp_g", "Tp*", "Tp_b")
            doc.text(text[:1].upper() + text[1:] + ".")
        else:
            doc.text("The exact margins are shipped for the paper's Table 2 over w = 0.1…2.5; for this case run "
                     "`hypoid boundary` (with --fixed-mesh for a mesh of its own).")
    doc.table(HEADERS, boundary_rows(items), caption="The STD > Fs rule against the exact curves")
