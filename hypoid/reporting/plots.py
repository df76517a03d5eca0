"""Labels, colours and shared helpers of the figures, built from engine results.

The model is dimensionless; every label and scale, physical ones included, comes from
:mod:`hypoid.model.display`.  The figures themselves: :mod:`hypoid.reporting.spectrum_figure`,
:mod:`hypoid.reporting.time_figures`, :mod:`hypoid.reporting.map_figure`.
"""
from __future__ import annotations

import math

import pandas as pd

from hypoid import ImpactType
from hypoid.model.display import DIMENSIONLESS, Axis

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


#: Options of the HoloViews figures (the operating-map overlay): draw on a 2-D canvas, not with
#: WebGL (HoloViews' default), as every plain Bokeh figure here does.  These figures hold hundreds
#: to thousands of glyphs, which a canvas draws in a few ms; WebGL copies its whole buffer into
#: the page on every repaint, which in a browser without GPU compositing (headless Chromium here,
#: remote desktops, many VMs) took ~1.5 s of the page's CPU per slider step when the inspector's
#: four figures were HoloViews ones (profiled: ``drawImage``).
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
