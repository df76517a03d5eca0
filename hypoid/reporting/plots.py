"""Labels, colours and HoloViews elements for the dashboard, built from engine results.

The time-domain functions return an overlay of the *same structure* whatever the data (also for
``None``), so a ``DynamicMap`` re-rendering it updates Bokeh's data sources in place (zoom is
kept) instead of rebuilding the plot.  The model is dimensionless; each function draws in the
``units`` it is given (:class:`hypoid.model.display.DisplayUnits`) and its labels say in which unit.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import holoviews as hv

from hypoid import ImpactType
from hypoid.model.display import DIMENSIONLESS, Axis, DisplayUnits

#: The dimensionless labels (the model's quantities); every label and scale, physical ones
#: included, comes from :mod:`hypoid.model.display`.
W_LABEL = DIMENSIONLESS.frequency.title
STD_LABEL = DIMENSIONLESS.fd_std.title
MEAN_LABEL = DIMENSIONLESS.fd_mean.title
FD_LABEL = DIMENSIONLESS.force.title
P_LABEL = DIMENSIONLESS.displacement.title
DP_LABEL = DIMENSIONLESS.velocity.title
T_LABEL = DIMENSIONLESS.time.title
AMP_LABEL = DIMENSIONLESS.amplitude.title
ORDER_LABEL = "harmonic order (× mesh frequency)"


def time_dims(units: DisplayUnits = DIMENSIONLESS) -> dict[str, hv.Dimension]:
    """Dimensions of the time-domain plots in ``units``.  The shaded band / zero line of each
    overlay carries the same dimensions as its curve: an annotation's default dimensions are
    (x, y), and as the first element of the overlay they would name the axes wherever the
    overlay's own ``xlabel`` / ``ylabel`` options are not applied (a new overlay built from it,
    options dropped)."""
    return {k: hv.Dimension(k, label=getattr(units, ax).title)
            for k, ax in (("t", "time"), ("p", "displacement"), ("dp", "velocity"), ("fd", "force"))}


_DIMS = time_dims()
T_DIM, P_DIM, DP_DIM, FD_DIM = _DIMS["t"], _DIMS["p"], _DIMS["dp"], _DIMS["fd"]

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


#: Options of every HoloViews figure here: draw on a 2-D canvas, not with WebGL (HoloViews'
#: default).  These figures hold hundreds to thousands of glyphs, which a canvas draws in a few
#: ms; WebGL copies its whole buffer into the page on every repaint, which in a browser without
#: GPU compositing (headless Chromium here, remote desktops, many VMs) took ~1.5 s of the page's
#: CPU per slider step for the inspector's four figures (profiled: ``drawImage``).
CANVAS = {"backend_opts": {"plot.output_backend": "canvas"}}


def impact_label(t: ImpactType) -> str:
    return f"{t.name}: {SHORT.get(t, t.description)}"


def points_frame(result) -> pd.DataFrame:
    """One row per sweep point: branch, frequency, values, impact type (name and description)."""
    if result is None:
        return pd.DataFrame({c: [] for c in ["branch", "frequency", "fd_std", "fd_mean", "impact"]})
    frames = []
    for d in result.directions:
        frames.append(pd.DataFrame({"branch": d, "frequency": result.frequency,
                                    **{k: result.values(k, d) for k in ("fd_std", "fd_mean")},
                                    "impact": result.values("impact", d).astype(int),
                                    **{k: result.values(k, d) for k in ("end_p", "end_v")}}))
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
def _sim_arrays(sim, units: DisplayUnits = DIMENSIONLESS) -> dict[str, np.ndarray]:
    """t, p, p', Fd of a simulation in ``units`` (empty arrays for None)."""
    if sim is None:
        return {k: np.zeros(0) for k in ("t", "p", "dp", "fd")}
    return {"t": units.time.to_display(sim.t), "p": units.displacement.to_display(sim.p),
            "dp": units.velocity.to_display(sim.dp), "fd": units.force.to_display(sim.fd)}


def _guided_curve(sim, units: DisplayUnits, x: str, y: str, guide, color: str, title: str) -> hv.Overlay:
    """The curve ``y`` against ``x`` (of t, p, dp, fd) over a guide element (band or line,
    ``guide(dims)``) sharing its dimensions, so the axis labels are the curve's whatever the
    overlay is later combined with."""
    data, d = _sim_arrays(sim, units), time_dims(units)
    dims = [d[x], d[y]]
    curve = hv.Curve((data[x], data[y]), *dims).opts(color=color, line_width=1.2)
    return (guide(dims) * curve).opts(title=title, responsive=True, height=240, show_grid=True,
                                      xlabel=dims[0].label, ylabel=dims[1].label, **CANVAS)


def p_history(sim, title: str = "", units: DisplayUnits = DIMENSIONLESS) -> hv.Overlay:
    """p(t) with the backlash zone |p| < b shaded (contact is lost inside it)."""
    b = units.displacement.scale
    return _guided_curve(sim, units, "t", "p", lambda dims: hv.HSpan(-b, b, kdims=dims).opts(
        color="#90a4ae", alpha=0.25), "#1f4e79", title)


def fd_history(sim, title: str = "", units: DisplayUnits = DIMENSIONLESS) -> hv.Overlay:
    """Fd(t) with the zero line (Fd = 0 while the teeth are apart)."""
    return _guided_curve(sim, units, "t", "fd", lambda dims: hv.HLine(0, kdims=dims).opts(
        color="#555555", line_dash="dashed", line_width=1), "#b71c1c", title)


def phase_plane(sim, title: str = "", units: DisplayUnits = DIMENSIONLESS) -> hv.Overlay:
    """The orbit in the p–p′ plane with the backlash zone -b < p < b shaded."""
    b = units.displacement.scale
    return _guided_curve(sim, units, "p", "dp", lambda dims: hv.VSpan(-b, b, kdims=dims).opts(
        color="#90a4ae", alpha=0.25), "#4a148c", title)


def fd_spectrum(sim, max_order: float = 6.0, title: str = "", units: DisplayUnits = DIMENSIONLESS) -> hv.Spikes:
    """One-sided amplitude spectrum of Fd against harmonic order (sub-harmonics show as
    lines between the integers)."""
    if sim is None:
        order, amp = np.zeros(0), np.zeros(0)
    else:
        order, amp = sim.spectrum()
        keep = (order > 0) & (order <= max_order)
        order, amp = order[keep], units.amplitude.to_display(amp[keep])
    return hv.Spikes((order, amp), hv.Dimension("order", label=ORDER_LABEL),
                     hv.Dimension("amplitude", label=units.amplitude.title)).opts(
        color="#00695c", line_width=2, responsive=True, height=240, show_grid=True, title=title,
        xlim=(0, max_order), **CANVAS)


def poincare_plot(points, title: str = "", units: DisplayUnits = DIMENSIONLESS) -> hv.Overlay:
    """Stroboscopic points (p, p') at t = kT (``(n, 2)``, model units; None: empty) with the
    backlash lines p = ±b: a period-m orbit shows m dots, a non-periodic response a cloud."""
    d = time_dims(units)
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, float)
    p, v = units.displacement.to_display(pts[:, 0]), units.velocity.to_display(pts[:, 1])
    b = units.displacement.scale
    lines = hv.VLine(-b, kdims=[d["p"], d["dp"]]).opts(color="#555555", line_dash="dashed", line_width=1) * \
        hv.VLine(b, kdims=[d["p"], d["dp"]]).opts(color="#555555", line_dash="dashed", line_width=1)
    dots = hv.Scatter((p, v), d["p"], d["dp"]).opts(color="#4a148c", size=4)
    return (lines * dots).opts(title=title, responsive=True, height=240, show_grid=True,
                               xlabel=d["p"].label, ylabel=d["dp"].label, **CANVAS)


def rescale_range(rng, old: Axis, new: Axis) -> None:
    """Carry the Bokeh range ``rng`` from ``old``'s display units to ``new``'s, so that the same
    model interval stays in view.  Needed after a zoom or pan: BokehJS then stops fitting a
    ``DataRange1d`` to the data (the user's view wins), so new data in new units alone would leave
    the view on the old numbers.  Unzoomed, BokehJS fits the range to the rescaled data anyway,
    and the rescaled range is that same fit.  A range not yet known (None, NaN) is left alone."""
    start, end = rng.start, rng.end
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (start, end)):
        return
    rng.update(start=new.to_display(old.from_display(float(start))),
               end=new.to_display(old.from_display(float(end))))
