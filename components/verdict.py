"""The boundary verdict: max STD / Fs and "jumps expected" or "linear" (Wang & Lim's criterion),
with what the jump analysis actually found in this sweep."""
from __future__ import annotations

import panel as pn

from .views import SweepView


def verdict(result, jumps=None, case=None) -> dict:
    """The numbers the verdict card shows.

    The paper's boundary: a jump appears when the dynamic mesh force STD exceeds the mean mesh
    force Fs.  ``ratio`` is max STD / Fs over both branches; ``found`` is what the jump analysis
    located (None while it is still running).  ``case``: ``result.case`` if already built."""
    s = result.summary()
    ratio = s["max_std_over_fs"]
    out = {"ratio": ratio, "expected": ratio > 1.0, "fs": s["fs"], "max_std": s["max_std"], "found": None}
    if jumps is not None:
        out.update(ratio=jumps.max_std_over_fs, expected=bool(jumps.criterion_jump), found=len(jumps.jumps),
                   kinds=sorted(set(j.kind for j in jumps.jumps)), hysteresis=list(jumps.hysteresis),
                   contact_loss=bool(jumps.contact_loss))
    out["exact"] = exact_margins(result, case)
    return out


def exact_margins(result, case=None) -> dict | None:
    """The exact boundary at this case's zeta (issue #16): Tp_g, Tp* and where the load sits.

    Only for a case of the paper's Table 2 over the default range (the shipped series, so the
    card stays instant); None otherwise."""
    from hypoid.analysis.exact_boundary import exact_margins as margins

    w = result.frequency
    if not (abs(w[0] - 0.1) < 1e-9 and abs(w[-1] - 2.5) < 1e-9):
        return None
    try:
        return margins(result.case if case is None else case)
    except Exception:  # noqa: BLE001  (the card must render whatever the case)
        return None


class VerdictView(SweepView):
    """A card: the ratio as a number, the verdict, and the located jumps."""


    def __init__(self, **kw):
        super().__init__(**kw)
        self.ratio = pn.indicators.Number(label="max Fd STD / Fs (–)", value=0.0, format="{value:.3f}",
                                          default_color="#1b5e20", colors=[(1.0, "#1b5e20"), (1e9, "#b71c1c")],
                                          font_size="28pt", title_size="10pt")
        # min_width: beside the number in a row of fixed-width neighbours (a notebook cell's
        # width), a stretching text was squeezed to 0 px and its words stacked a screen high
        self.text = pn.pane.Markdown("", sizing_mode="stretch_width", min_width=250, css_classes=["verdict-text"],
                                     stylesheets=["h3 { margin: 4px 0; }"])
        # the card's look as component styles, not the served template's CSS: the same in a notebook
        self._layout = pn.Row(self.ratio, self.text, sizing_mode="stretch_width", css_classes=["verdict"],
                              styles={"border-left": "6px solid #1f4e79", "padding-left": "8px",
                                      "background": "#f5f8fb"})
        # Redrawn when the jump analysis lands (a moment after the spectra), not also when the
        # sweep does: each text change re-lays out the page in the browser, and one arriving
        # together with the new spectra delays their first paint.
        self.runner.param.watch(self._on_jumps, ["jumps", "locating"])
        self.display.param.watch(self._update, ["current"])
        self._update()

    def _on_jumps(self, *events) -> None:
        if self.runner.jumps is not None or not self.runner.locating:
            self._update()

    def _update(self, *events) -> None:
        run = self.runner.run
        if run is None:
            self.text.object = "No sweep yet."
            return
        v = verdict(run.result, self.runner.jumps, run.case)
        u = self.display.current
        self.ratio.value = round(v["ratio"], 6)
        head = "**Jumps expected**" if v["expected"] else "**Linear**"
        force = u.force_text if u.is_physical else (lambda x: f"{x:.3f}")
        why = (f"max STD {force(v['max_std'])} {'exceeds' if v['expected'] else 'stays below'} "
               f"Fs = {force(v['fs'])}")
        if v["found"] is None:
            found = "locating jumps…" if self.runner.locating else "jump analysis failed (see the message above)"
        elif v["found"] == 0:
            found = "no jump found in this sweep"
        else:
            hz = u.frequency
            spans = ", ".join(f"{hz.text(a)}–{hz.text(b)}" if u.is_physical else f"{a:.3f}–{b:.3f}"
                              for a, b in v["hysteresis"]) or "none"
            found = (f"{v['found']} jump(s) located ({', '.join(v['kinds'])}); hysteresis "
                     f"{'(Hz)' if u.is_physical else 'ω/ωn'} {spans}")
        if v["found"] is not None:
            found += "; teeth lose contact" if v["contact_loss"] else "; teeth stay in contact"
        exact = ""
        if v.get("exact"):
            e = v["exact"]
            from hypoid.analysis.exact_boundary import margin_text

            freq = (lambda w: f"{u.frequency.text(w)} Hz") if u.is_physical else None
            exact = "\n\n**Exact boundary:** " + margin_text(e["tp"], e["tp_star"], e["tp_grazing"], e["w_cusp"],
                                                            e["w_grazing"], freq, back=e["tp_back_grazing"],
                                                            w_back=e["w_back_grazing"])
        self.text.object = f"### {head}\n{why} · {found}{exact}"

    def __panel__(self):
        return self._layout
