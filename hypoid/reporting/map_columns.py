"""What the operating map shows, as plain columns: cells, contours, boundary curves, in any units.

:class:`hypoid.reporting.map_figure.MapFigure` (the dashboard's and the report's Bokeh figure) and
:func:`hypoid.reporting.map_figure.map_overlay` (the notebook's HoloViews overlay) both draw these
columns, so the two pictures cannot disagree.  Input is the dataset of
:func:`hypoid.analysis.operating_map.operating_map` (or of ``hypoid map --regime``); frequencies
and loads come out in the :class:`~hypoid.model.display.DisplayUnits` given.
"""
from __future__ import annotations

import math

import numpy as np

from hypoid import ImpactType
from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.reporting import plots

#: Which branch the cells show: the up sweep, the down sweep, or the worse of both per cell.
VIEWS = ("worst", "up", "down")
VIEW_LABELS = {"worst": "worst of both", "up": "up sweep", "down": "down sweep"}
STATUS_LABELS = {1: "not converged", 2: "diverged"}
#: The cells' legend factors and colours: the spectra's impact labels and colours.
CELL_LABELS = [plots.impact_label(t) for t in plots.IMPACTS] + ["unknown", *STATUS_LABELS.values()]
CELL_COLORS = ([plots.IMPACT_COLORS[t] for t in plots.IMPACTS] + [plots.IMPACT_COLORS[ImpactType.UNKNOWN]]
               + ["#616161"] * len(STATUS_LABELS))
#: Fd STD / Fs contour levels; 1 (the paper's jump criterion) is drawn dashed.
CONTOUR_LEVELS = (0.5, 1.0)
CELL_COLUMNS = ("left", "right", "bottom", "top", "x", "y", "w", "tp", "rpm", "label", "type_up", "type_down",
                "ratio_up", "ratio_down", "hysteresis", "branch")


def edges(a: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres ``a``: midpoints, the ends half a spacing out."""
    a = np.asarray(a, float)
    if a.size == 1:
        half = max(abs(a[0]) * 0.01, 1e-3)
        return np.array([a[0] - half, a[0] + half])
    mid = 0.5 * (a[1:] + a[:-1])
    return np.r_[a[0] - (mid[0] - a[0]), mid, a[-1] + (a[-1] - mid[-1])]


def _labels(codes: np.ndarray, status: np.ndarray) -> np.ndarray:
    out = np.array([plots.impact_label(ImpactType(int(c))) if c else "unknown" for c in codes.ravel()], dtype=object)
    st = status.ravel()
    for code, name in STATUS_LABELS.items():
        out[st == code] = name
    return out.reshape(codes.shape)


def view_arrays(ds, view: str = "worst") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(impact, status, STD / Fs, branch) per (load, frequency) cell in ``view``; the branch is
    the one shown (for "worst": the one with the more severe type, up on a tie)."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; expected one of {VIEWS}")
    imp, st, ratio = ds["impact"].values, ds["status"].values, ds["std_over_fs"].values
    if view == "worst":
        down = imp[:, 1] > imp[:, 0]
        k = down.astype(int)
        take = (lambda a: np.take_along_axis(a, k[:, None, :], axis=1)[:, 0])
        return take(imp), take(st), ds["worst_std_over_fs"].values, np.where(down, "down", "up")
    d = 0 if view == "up" else 1
    return imp[:, d], st[:, d], ratio[:, d], np.full(imp[:, d].shape, view, dtype=object)


def cell_columns(ds, view: str = "worst", units: DisplayUnits = DIMENSIONLESS) -> dict:
    """One row per (load, frequency) cell: its rectangle and centre in ``units``, the label of
    ``view`` (the legend factor), and both branches' type and STD / Fs for the hover."""
    if ds is None or ds.sizes.get("tp", 0) == 0:
        return {k: [] for k in CELL_COLUMNS}
    w, tp = ds["frequency"].values, ds["tp"].values
    fx, fy = units.frequency.to_display, units.load.to_display
    ex, ey = fx(edges(w)), fy(edges(tp))
    nt, nw = tp.size, w.size
    imp, st, _, branch = view_arrays(ds, view)
    names = np.array([t.name for t in ImpactType], dtype=object)
    both = ds["impact"].values
    rpm = units.speed.to_display(w) if units.speed else np.full(nw, np.nan)
    return {"left": np.tile(ex[:-1], nt), "right": np.tile(ex[1:], nt),
            "bottom": np.repeat(ey[:-1], nw), "top": np.repeat(ey[1:], nw),
            "x": np.tile(fx(w), nt), "y": np.repeat(fy(tp), nw), "w": np.tile(w, nt), "tp": np.repeat(tp, nw),
            "rpm": np.tile(rpm, nt), "label": _labels(imp, st).ravel().tolist(),
            "type_up": names[both[:, 0]].ravel().tolist(), "type_down": names[both[:, 1]].ravel().tolist(),
            "ratio_up": ds["std_over_fs"].values[:, 0].ravel(), "ratio_down": ds["std_over_fs"].values[:, 1].ravel(),
            "hysteresis": np.where(ds["hysteresis"].values.ravel() > 0, "yes (up ≠ down)", "no").tolist(),
            "branch": np.asarray(branch).ravel().tolist()}


def hysteresis_columns(cells: dict) -> dict:
    """The cells flagged as hysteresis (their rectangles), for the hatched overlay."""
    keep = np.array([h != "no" for h in cells["hysteresis"]], bool)
    return {k: np.asarray(cells[k])[keep] for k in ("left", "right", "bottom", "top")}


def contour_columns(ds, view: str = "worst", units: DisplayUnits = DIMENSIONLESS,
                    levels=CONTOUR_LEVELS) -> dict:
    """The Fd STD / Fs contours of ``view`` as polylines: ``xs``, ``ys`` (display units), ``level``."""
    out = {"xs": [], "ys": [], "level": []}
    if ds is None or ds.sizes.get("tp", 0) < 2 or ds.sizes.get("frequency", 0) < 2:
        return out
    from contourpy import contour_generator

    _, _, ratio, _ = view_arrays(ds, view)
    gen = contour_generator(units.frequency.to_display(ds["frequency"].values),
                            units.load.to_display(ds["tp"].values), np.ma.masked_invalid(ratio))
    for level in levels:
        for line in gen.lines(level):
            out["xs"].append(line[:, 0])
            out["ys"].append(line[:, 1])
            out["level"].append(float(level))
    return out


def boundary_columns(boundary: dict | None, units: DisplayUnits = DIMENSIONLESS, w_range=None) -> dict:
    """The exact boundary (:func:`hypoid.analysis.operating_map.boundary_of`) in ``units``:
    ``grazing`` and ``fold`` polylines, ``cusps`` (observable ones), and the horizontal lines of
    the critical load Tp* and the grazing load Tp_g across ``w_range`` (model frequencies)."""
    fx, fy = units.frequency.to_display, units.load.to_display
    out = {k: {"xs": [], "ys": []} for k in ("grazing", "fold")}
    out["cusps"] = {"x": [], "y": [], "w": [], "tp": []}
    out["critical"] = {"x": [], "y": [], "tp": []}
    out["grazing_load"] = {"x": [], "y": [], "tp": []}
    if boundary is None:
        return out
    for kind, _, w, tp in boundary["curves"]:
        if kind in out:
            out[kind]["xs"].append(fx(w))
            out[kind]["ys"].append(fy(tp))
    cw, ctp, obs = boundary["cusps"]
    out["cusps"] = {"x": fx(cw[obs]), "y": fy(ctp[obs]), "w": cw[obs], "tp": ctp[obs]}
    lo, hi = w_range if w_range is not None else (np.nan, np.nan)
    for key, value in (("critical", boundary["critical_load"]), ("grazing_load", boundary["grazing_load"])):
        if math.isfinite(value) and math.isfinite(lo):
            out[key] = {"x": fx(np.array([lo, hi])), "y": fy(np.array([value, value])), "tp": [value, value]}
    return out


def load_line(ds, tp: float | None, units: DisplayUnits = DIMENSIONLESS) -> dict:
    """The current load as a horizontal line across the map's frequencies."""
    if ds is None or tp is None or not math.isfinite(tp):
        return {"x": [], "y": []}
    w = ds["frequency"].values
    return {"x": units.frequency.to_display(np.array([w[0], w[-1]])),
            "y": units.load.to_display(np.array([tp, tp]))}


def map_tooltips(units: DisplayUnits) -> list:
    """Hover of a cell: where it is (in ``units``) and both branches' type and STD / Fs."""
    f, load = units.frequency, units.load
    where = [(f.short, f"@x{{{f.fmt}}}")]
    if units.speed:
        where += [(units.speed.short, f"@rpm{{{units.speed.fmt}}}"), ("ω/ωn", "@w{0.000}")]
    where.append((load.short, f"@y{{{load.fmt}}}"))
    if units.is_physical:
        where.append(("Tp", "@tp{0.000}"))
    return where + [("up sweep", "@type_up, STD/Fs @ratio_up{0.000}"),
                    ("down sweep", "@type_down, STD/Fs @ratio_down{0.000}"), ("hysteresis", "@hysteresis")]


def nearest_cell(ds, w: float, tp: float) -> tuple[float, float]:
    """The map's (load, frequency) grid point nearest model (``w``, ``tp``)."""
    tps, ws = ds["tp"].values, ds["frequency"].values
    return float(tps[int(np.argmin(np.abs(tps - tp)))]), float(ws[int(np.argmin(np.abs(ws - w)))])
