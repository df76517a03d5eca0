"""The operating-map section of the case report: the dashboard's map figure, offline.

The same :class:`~hypoid.reporting.map_figure.MapFigure` and ``ZetaLoadFigure`` as the dashboard's
"Operating map" tab, drawn once (no tap, no refinement) with the exact boundary curves and the
case's load line, plus a table of what the map says at the case's load.
"""
from __future__ import annotations

import math

import numpy as np

from hypoid.analysis.operating_map import REFINEMENT_LOADS, boundary_of, operating_map, zeta_series
from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.reporting.map_figure import MapFigure, ZetaLoadFigure

NOTE = ("Each cell is one point of a sweep at that load, coloured by the more severe impact type of the up "
        "and down sweep (colours as in the spectra); hatched: hysteresis (up ≠ down); dashed: Fd STD / Fs = 1. "
        "The exact boundary: grazing curve (contact is lost below it), fold curves (the jump edges) meeting at "
        "the cusp ★, whose load is the critical load Tp* (no jump above it). Black: this case's load. "
        "Hover a cell for both branches.")


def report_map(case, frequencies, settings, loads: int = REFINEMENT_LOADS[0], table=None, boundary: bool = True):
    """The map of ``case`` over ``loads`` loads of the table's range at the report's frequencies,
    with the exact boundary curves (a ValidationError from them is noted, not raised)."""
    ds = operating_map(case, n_loads=loads, frequencies=frequencies, settings=settings, table=table)
    if boundary:
        from hypoid.analysis.exact_boundary import boundary_curves
        from hypoid.analysis.operating_map import attach_boundary
        from hypoid.model.errors import ValidationError

        try:
            curves = boundary_curves(case, float(ds["frequency"][0]), float(ds["frequency"][-1]), "tp", table=table,
                                     settings=settings, period_doubling=False)
            ds = attach_boundary(ds, curves)
        except ValidationError as err:
            ds.attrs["boundary_notes"] = f"exact boundary not computed: {err}"
    return ds


def map_rows(ds, tp: float, units: DisplayUnits = DIMENSIONLESS) -> list[list]:
    """What the map says at the load row nearest ``tp``: impact types present, hysteresis span,
    max STD / Fs, and the exact critical and grazing loads."""
    i = int(np.argmin(np.abs(ds["tp"].values - tp)))
    row = ds.isel(tp=i)
    w = ds["frequency"].values
    hyst = w[row["hysteresis"].values.astype(bool)]
    names = sorted({int(c) for c in row["worst_impact"].values})
    from hypoid.numerics.impact import ImpactType

    b = boundary_of(ds)
    fmt = (lambda x: "n/a" if x is None or not math.isfinite(x) else f"{units.load.text(x)} {units.load.unit}")
    return [["nearest map load", fmt(float(row["tp"]))],
            ["impact types at this load (worst of both)", ", ".join(ImpactType(c).name for c in names)],
            ["hysteresis at this load, ω/ωn", f"{hyst.min():.3f}–{hyst.max():.3f}" if hyst.size else "none"],
            ["max Fd STD / Fs at this load", f"{float(row['worst_std_over_fs'].max()):.3f}"],
            ["critical load Tp* (cusp)", fmt(b["critical_load"] if b else math.nan)],
            ["grazing load Tp_g", fmt(b["grazing_load"] if b else math.nan)]]


def add_map_section(doc, ds, case, units: DisplayUnits = DIMENSIONLESS, anchor: str = "operating-map") -> None:
    """Heading, note, the map and (ζ, Tp) figures and the table of :func:`map_rows`."""
    doc.heading("Operating map", anchor=anchor)
    doc.text(NOTE, css="note")
    fig = MapFigure(units=units, view="worst", interactive=True)
    fig.update(ds)
    fig.update_boundary(boundary_of(ds))
    fig.set_load(case.tp)
    fig.set_status(f"Operating map, ζ {case.zeta:g}: {ds.sizes['tp']} loads × {ds.sizes['frequency']} "
                   "frequencies, worst of both branches")
    doc.plot(fig.figure)
    zeta = ZetaLoadFigure(units=units)
    w = ds["frequency"].values
    series = zeta_series(case, float(w[0]), float(w[-1]))
    zeta.update(series, case.zeta, case.tp)
    if series is not None:
        doc.plot(zeta.figure)
    notes = ds.attrs.get("boundary_notes", "")
    doc.table(["quantity", "value"], map_rows(ds, case.tp, units),
              caption="The map at this case's load" + (f" ({notes})" if notes else ""))
