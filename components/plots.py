"""Labels, colours and HoloViews elements for the dashboard, built from engine results.

The time-domain functions return an overlay of the *same structure* whatever the data (also for
``None``), so a ``DynamicMap`` re-rendering it updates Bokeh's data sources in place (zoom is
kept) instead of rebuilding the plot.  The model is dimensionless; the labels say in which unit.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import holoviews as hv

from hypoid import ImpactType

W_LABEL = "ω/ωn (–)"
STD_LABEL = "Fd STD (–, dimensionless mesh force)"
MEAN_LABEL = "Fd mean (–, dimensionless mesh force)"
FD_LABEL = "Fd (–, dimensionless mesh force)"
P_LABEL = "p (half backlash b)"
DP_LABEL = "p′ (b ωn)"
T_LABEL = "t (1/ωn)"
ORDER_LABEL = "harmonic order (× mesh frequency)"
#: Dimensions of the time-domain plots.  The shaded band / zero line of each overlay carries the
#: same dimensions as its curve: an annotation's default dimensions are (x, y), and as the first
#: element of the overlay they would name the axes wherever the overlay's own ``xlabel`` /
#: ``ylabel`` options are not applied (a new overlay built from it, options dropped).
T_DIM = hv.Dimension("t", label=T_LABEL)
P_DIM = hv.Dimension("p", label=P_LABEL)
DP_DIM = hv.Dimension("dp", label=DP_LABEL)
FD_DIM = hv.Dimension("fd", label=FD_LABEL)
AMP_LABEL = "|Fd| amplitude (–)"

IMPACTS = [t for t in ImpactType if t.value]
#: Colour per impact type: blues for no impact, warm for single-sided, red for double-sided.
IMPACT_COLORS = {ImpactType.UNKNOWN: "#9e9e9e", ImpactType.N1: "#2c7bb6", ImpactType.N2: "#74add1",
                 ImpactType.N3: "#4575b4", ImpactType.S1: "#fdae61", ImpactType.S2: "#a6611a",
                 ImpactType.D: "#d7191c"}
SHORT = {ImpactType.N1: "no impact, drive side", ImpactType.N2: "no contact",
         ImpactType.N3: "no impact, back side", ImpactType.S1: "single-sided, drive",
         ImpactType.S2: "single-sided, back", ImpactType.D: "double-sided"}
BRANCH_DASH = {"up": "solid", "down": "dotted"}
BRANCH_MARKER = {"up": "circle", "down": "triangle"}
VARS = {"fd_std": STD_LABEL, "fd_mean": MEAN_LABEL}


def impact_label(t: ImpactType) -> str:
    return f"{t.name}: {SHORT.get(t, t.description)}"


def points_frame(result) -> pd.DataFrame:
    """One row per sweep point: branch, frequency, values, impact type (name and description)."""
    if result is None:
        return pd.DataFrame({c: [] for c in ["branch", "frequency", "fd_std", "fd_mean", "impact"]})
    ds = result.dataset
    frames = []
    for d in result.directions:
        b = ds.sel(direction=d)
        frames.append(pd.DataFrame({"branch": d, "frequency": ds["frequency"].values,
                                    "fd_std": b["fd_std"].values, "fd_mean": b["fd_mean"].values,
                                    "impact": b["impact"].values.astype(int),
                                    "end_p": b["end_p"].values, "end_v": b["end_v"].values}))
    return pd.concat(frames, ignore_index=True)


def hysteresis_spans(jumps) -> list[tuple[float, float]]:
    return [] if jumps is None else [(float(a), float(b)) for a, b in jumps.hysteresis]


def jump_positions(jumps) -> list[float]:
    if jumps is None:
        return []
    # w_located is None when the analysis did not refine; then the grid midpoint
    return [float(j.w_located) if j.w_located is not None else 0.5 * (j.w_before + j.w_after)
            for j in jumps.jumps]


# -- time domain ------------------------------------------------------------------------------
def _sim_arrays(sim):
    if sim is None:
        e = np.zeros(0)
        return e, e, e, e
    return sim.t, sim.p, sim.dp, sim.fd


def _guided_curve(guide, x, y, dims, color: str, labels: tuple[str, str], title: str) -> hv.Overlay:
    """A curve over a guide element (band or line) sharing its dimensions, so the axis labels
    are the curve's whatever the overlay is later combined with."""
    curve = hv.Curve((x, y), *dims).opts(color=color, line_width=1.2)
    return (guide * curve).opts(title=title, responsive=True, height=240, show_grid=True,
                                xlabel=labels[0], ylabel=labels[1])


def p_history(sim, title: str = "") -> hv.Overlay:
    """p(t) with the backlash zone |p| < 1 shaded (contact is lost inside it)."""
    t, p, _, _ = _sim_arrays(sim)
    dims = [T_DIM, P_DIM]
    band = hv.HSpan(-1, 1, kdims=dims).opts(color="#90a4ae", alpha=0.25)
    return _guided_curve(band, t, p, dims, "#1f4e79", (T_LABEL, P_LABEL), title)


def fd_history(sim, title: str = "") -> hv.Overlay:
    """Fd(t) with the zero line (Fd = 0 while the teeth are apart)."""
    t, _, _, fd = _sim_arrays(sim)
    dims = [T_DIM, FD_DIM]
    zero = hv.HLine(0, kdims=dims).opts(color="#555555", line_dash="dashed", line_width=1)
    return _guided_curve(zero, t, fd, dims, "#b71c1c", (T_LABEL, FD_LABEL), title)


def phase_plane(sim, title: str = "") -> hv.Overlay:
    """The orbit in the p–p′ plane with the backlash zone -1 < p < 1 shaded."""
    _, p, dp, _ = _sim_arrays(sim)
    dims = [P_DIM, DP_DIM]
    zone = hv.VSpan(-1, 1, kdims=dims).opts(color="#90a4ae", alpha=0.25)
    return _guided_curve(zone, p, dp, dims, "#4a148c", (P_LABEL, DP_LABEL), title)


def fd_spectrum(sim, max_order: float = 6.0, title: str = "") -> hv.Spikes:
    """One-sided amplitude spectrum of Fd against harmonic order (sub-harmonics show as
    lines between the integers)."""
    if sim is None:
        order, amp = np.zeros(0), np.zeros(0)
    else:
        order, amp = sim.spectrum()
        keep = (order > 0) & (order <= max_order)
        order, amp = order[keep], amp[keep]
    return hv.Spikes((order, amp), hv.Dimension("order", label=ORDER_LABEL),
                     hv.Dimension("amplitude", label=AMP_LABEL)).opts(
        color="#00695c", line_width=2, responsive=True, height=240, show_grid=True, title=title,
        xlim=(0, max_order))
