"""The case report: one self-contained, interactive HTML file for a colleague without a server.

``case_report(case)`` sweeps the case up and down, locates the jumps and writes the page:
the parameters, the Fd STD and mean spectra (impact markers, Fs, hysteresis shading, located
jumps -- the dashboard's own plots from :mod:`hypoid.reporting.plots`, so both look the same), the
table of jumps, the boundary verdict (max STD / Fs), a time history and phase plane for every
impact type that occurs, and the provenance (version, solver settings, grid, date).  Plots are
Bokeh (zoom, pan, hover) with BokehJS inlined; the page makes no network request
(:mod:`hypoid.reporting.offline`).

For the dashboard's "Export report" button pass what it already has (no recomputation)::

    pn.widgets.FileDownload(callback=lambda: report_file(runner.result, runner.jumps),
                            filename=report_filename(runner.result))
"""
from __future__ import annotations

import html as _html
import io
import math
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from hypoid._version import __version__
from hypoid.analysis.jumps import find_jumps
from hypoid.model.case import LoadCase
from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.model.errors import ValidationError
from hypoid.model.units import TABLE1_ASSUMPTIONS, PhysicalSystem
from hypoid.numerics.impact import ImpactType
from hypoid.numerics.tangent import MOTION_NAMES
from hypoid.reporting.gallery import representatives
from hypoid.reporting.offline import OfflineDocument
from hypoid.reporting.bifurcation_figure import BifurcationFigure
from hypoid.reporting.spectrum_figure import SpectrumFigure
from hypoid.reporting.time_figures import HEIGHT, history_figures
from hypoid.solve.settings import SolverSettings
from hypoid.solve.sweep import SweepResult, simulate, sweep

#: Mesh periods recorded for each representative time history (enough to show a period-2 orbit
#: twice; more only adds bytes).
HISTORY_PERIODS = 6
PAPER_REFERENCE = ("J. Wang and T. C. Lim, On the Boundary between Nonlinear Jump Phenomenon and Linear "
                   "Response of Hypoid Gear Dynamics, Advances in Acoustics and Vibration 2011, 583678, "
                   "doi:10.1155/2011/583678")


def fmt(x, digits: int = 4) -> str:
    """A number for a table cell (``–`` for missing)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def versions() -> dict[str, str]:
    """Versions of what computed and drew the report."""
    import bokeh
    import holoviews
    import numba
    import scipy

    return {"hypoid": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "scipy": scipy.__version__, "holoviews": holoviews.__version__,
            "bokeh": bokeh.__version__}


def representative_simulations(result: SweepResult, periods: int = HISTORY_PERIODS) -> list:
    """``(type, branch, Simulation)`` per impact type of the sweep, at the dashboard gallery's
    representative point (middle of the type's longest stretch), started from that point's
    recorded end state so the history is that branch's orbit."""

    out = []
    for t, (branch, w) in representatives(result).items():
        pt = result.point(branch, w)
        sim = simulate(result.case, pt["frequency"], x0=(pt["end_p"], pt["end_v"]), periods=periods,
                       settings=result.settings)
        out.append((t, branch, sim))
    return out


def spectrum_figure(result: SweepResult, jumps, var: str, x_range=None, height: int | None = None,
                    name_suffix: str = "", units: DisplayUnits = DIMENSIONLESS):
    """The dashboard's spectrum (:class:`hypoid.reporting.spectrum_figure.SpectrumFigure`, plain Bokeh)
    showing ``result`` in ``units``, without its "selected point" ring (nothing is selected in a
    report).

    ``name_suffix`` keeps the Bokeh model names (``spectrum-fd_std``, ``markers-fd_std``) unique
    when one page holds several spectra of the same variable."""

    sf = SpectrumFigure(var, x_range=x_range, units=units)
    sf.update(result, jumps)
    fig = sf.figure
    for legend in fig.legend:
        legend.items = [i for i in legend.items
                        if not any(getattr(r, "data_source", None) is sf.selected for r in i.renderers)]
    fig.renderers = [r for r in fig.renderers if getattr(r, "data_source", None) is not sf.selected]
    if height is not None:
        fig.height = height
    if name_suffix:
        fig.name += name_suffix
        sf.markers.name += name_suffix
    return fig


def spectrum_pair(doc: OfflineDocument, result: SweepResult, jumps, title: str = "",
                  units: DisplayUnits = DIMENSIONLESS) -> list:
    """STD above mean, full width, one shared frequency axis (zooming one zooms both)."""
    std = spectrum_figure(result, jumps, "fd_std", units=units)
    mean = spectrum_figure(result, jumps, "fd_mean", x_range=std.x_range, units=units)
    std.title.text, mean.title.text = f"{title}Fd STD", f"{title}Fd mean"
    doc.plot(std)
    doc.plot(mean)
    return [std, mean]


def add_bifurcation_diagram(doc: OfflineDocument, result: SweepResult, units: DisplayUnits = DIMENSIONLESS,
                            title: str = "", name_suffix: str = "") -> None:
    """The bifurcation diagram (:mod:`hypoid.reporting.bifurcation_figure`, the dashboard's) and a
    count of the kinds of motion, where the sweep kept stroboscopic samples."""
    if "sample_p" not in result.dataset:
        return
    doc.heading(f"{title}Bifurcation diagram", level=3, anchor=f"bifurcation{name_suffix}")
    doc.text("Stroboscopic samples of p (t = kT, the last periods of each point's steady window): a "
             "period-m response shows m dots, a non-periodic one a cloud; hollow markers are points "
             "that are not periodic (magenta chaotic, purple quasi-periodic, grey not converged).", css="note")
    bf = BifurcationFigure(units=units)
    bf.update(result)
    bf.figure.name += name_suffix
    for src in bf.sources.values():
        src.name += name_suffix
    doc.plot(bf.figure)
    motion = result.dataset["motion"].values.astype(int)
    lam = result.dataset["lyapunov"].values
    rows = []
    for code, name in enumerate(MOTION_NAMES):
        n = int((motion == code).sum())
        if n:
            vals = lam[(motion == code) & np.isfinite(lam)]
            rows.append([name.replace("_", "-"), n, fmt(float(vals.max()), 5) if vals.size else "–"])
    doc.table(["motion", "points", "largest λ max"], rows,
              caption="Kinds of motion from the largest Lyapunov exponent λ (per unit dimensionless time)")


def parameter_rows(case: LoadCase) -> tuple[list, list]:
    """(scalar rows, harmonic rows) of a case for the parameter tables."""
    scalars = [["Tp (dimensionless pinion torque)", case.tp], ["ζ (mesh damping ratio)", case.zeta],
               ["η (inertia / radius ratio)", case.mesh.eta], ["Fs = (1 + η) Tp (mean mesh force)", case.fs],
               ["damping model", case.damping], ["coast / drive stiffness", case.coast_ratio]]
    harmonics = []
    for q, s in case.mesh.series.items():
        for n, (a, ph) in enumerate(zip(s.amplitudes, s.phases), start=1):
            harmonics.append([q, n, float(a), float(ph), round(float(ph) / math.pi, 6)])
    return scalars, harmonics


def system_rows(system) -> list[list]:
    """The physical gear pair of a report in physical units: its data, what the model makes
    of it, and the frequency scale."""

    s = system
    rows = [[p.label, f"{getattr(s, n):.6g}"] for n, p in s.param.objects("existing").items() if n != "name"]
    rows += [["ωn = √(kmm / mem) (natural frequency)", f"{s.omega_n:.6g} rad/s"],
             ["mem (mean equivalent mass)", f"{s.m_em:.6g} kg"],
             ["η = λgm² Ip / (λpm² Ig)", f"{s.eta:.6g}"],
             ["Tp~ = λpm Tp / (b ωn² Ip) (dimensionless load)", f"{s.tp:.6g}"],
             ["Fs = Tp / λpm (mean mesh force)", f"{s.fs_newton:.6g} N"],
             ["force scale kmm b (N per unit of model force)", f"{s.force_scale:.6g} N"],
             ["ω/ωn = 1: mesh frequency", f"{s.mesh_hz(1.0):.6g} Hz"],
             ["ω/ωn = 1: pinion speed", f"{s.pinion_rpm(1.0):.6g} rpm"]]
    table1 = PhysicalSystem.table1().to_dict()
    if all(s.to_dict()[k] == v for k, v in table1.items() if k not in ("torque", "zeta")):
        rows.append(["assumptions (Table 1 pair)", TABLE1_ASSUMPTIONS])
    return rows


def impact_counts(result: SweepResult) -> dict[str, dict[str, int]]:
    """Points of each impact type per branch."""
    ds = result.dataset
    return {d: {t.name: int((ds["impact"].sel(direction=d).values == t.value).sum()) for t in ImpactType}
            for d in result.directions}


def flagged_rows(result: SweepResult) -> list[list]:
    """Points that did not converge or diverged: their flag in place of their values."""
    ds, rows = result.dataset, []
    for d in result.directions:
        b = ds.sel(direction=d)
        for w, st in zip(result.frequency, b["status"].values):
            if st:
                flag = "diverged" if st == 2 else "not converged"
                rows.append([d, f"{w:.4f}", flag, flag, flag])
    return rows


def jump_rows(jumps, units: DisplayUnits = DIMENSIONLESS) -> list[list]:
    """One row per jump; in physical units the located frequency also in Hz and the STD in N."""
    rows = []
    for j in jumps.jumps:
        w = j.w_located if j.w_located is not None else j.w
        where = f"{w:.4f}" + ("" if j.w_located is not None else " (grid midpoint)")
        row = [j.branch, where, f"{j.w_before:.3f} → {j.w_after:.3f}", j.kind,
               f"{units.force_text(j.std_before)} → {units.force_text(j.std_after)}",
               f"{ImpactType(j.impact_before).name} → {ImpactType(j.impact_after).name}"]
        if units.is_physical:
            row.insert(2, units.frequency.text(w))
        rows.append(row)
    return rows


def verdict_text(jumps, units: DisplayUnits = DIMENSIONLESS) -> tuple[str, bool]:
    """The boundary verdict and whether the criterion agrees with the jumps found."""
    expected = jumps.criterion_jump
    found = len(jumps.jumps)
    head = "Jumps expected" if expected else "Linear"
    text = (f"{head}: max Fd STD / Fs = {jumps.max_std_over_fs:.3f} ({'above' if expected else 'below'} 1; "
            f"max STD {units.force_text(jumps.max_std)}, Fs {units.force_text(jumps.fs)}). "
            f"{found} jump(s) located; the STD > Fs criterion "
            f"{'agrees' if jumps.criterion_agrees else 'does NOT agree'} with the jumps found; "
            f"{'the teeth lose contact' if jumps.contact_loss else 'the teeth stay in contact'}.")
    return text, bool(jumps.criterion_agrees)


def add_impact_gallery(doc: OfflineDocument, result: SweepResult, periods: int = HISTORY_PERIODS,
                       units: DisplayUnits = DIMENSIONLESS) -> list:
    """One row per impact type present: p(t), Fd(t) and the phase plane."""
    sims = representative_simulations(result, periods)
    for t, branch, sim in sims:
        where = f"{units.frequency_text(sim.w)}, {branch} sweep"
        doc.heading(f"{t.name}: {t.family}", level=3)
        doc.text(f"{t.description}. Shown at {where} (middle of its longest stretch); "
                 f"Fd STD {units.force_text(sim.stats['fd_std'])}, mean {units.force_text(sim.stats['fd_mean'])}, "
                 f"period-{sim.period}." if sim.period > 0 else f"{t.description}. Shown at {where}.")
        doc.plots(history_plots(sim, f"{t.name}, {where}: ", units=units), ncols=3)
    return sims


def history_plots(sim, prefix: str = "", phase: bool = True, units: DisplayUnits = DIMENSIONLESS,
                  height: int = HEIGHT) -> list:
    """p(t), Fd(t) (and the phase plane) of a simulation in ``units``: the dashboard's figures."""
    return history_figures(sim, prefix, units=units, kinds=("p", "fd", "phase") if phase else ("p", "fd"),
                           height=height)


def provenance_rows(settings: SolverSettings, frequencies: np.ndarray, directions, seconds: float,
                    command: str | None = None) -> list[list]:
    rows = [["created (UTC)", datetime.now(timezone.utc).isoformat(timespec="seconds")]]
    rows += [[f"{k} version", v] for k, v in versions().items()]
    rows += [["frequency grid", f"{frequencies[0]:g} … {frequencies[-1]:g}, {frequencies.size} points"
              + (f", step {np.min(np.diff(frequencies)):g}" if frequencies.size > 1 else "")],
             ["sweep directions", ", ".join(directions)],
             ["compute time (sweep + jumps + histories)", f"{seconds:.2f} s"]]
    rows += [[f"solver: {k}", str(v)] for k, v in settings.to_dict().items()]
    if command:
        rows.append(["command", command])
    rows.append(["model", PAPER_REFERENCE])
    return rows


def case_report(case: LoadCase | None = None, frequencies=None, settings: SolverSettings | None = None, *,
                direction: str = "both", method: str | None = None, result: SweepResult | None = None,
                jumps=None, refine: bool = True, path=None, title: str | None = None,
                command: str | None = None, units=None, system=None, mesh_table: str | None = None,
                operating_map=False, map_loads: int = 12, table=None) -> str:
    """The case report as an HTML string (also written to ``path`` if given).

    Either a ``case`` (swept over ``frequencies``, default w = 0.1..2.5 step 0.01, with
    ``settings``/``method``) or a finished ``result`` (its case and settings are used).  ``jumps``
    is a :class:`hypoid.analysis.jumps.JumpAnalysis` of ``result``; computed (``refine``) when missing.
    ``units="physical"`` (with a :class:`~hypoid.model.units.PhysicalSystem` ``system``, default the
    paper's Table 1 pair at the case's Tp) draws every axis in Hz, N, µm and ms and adds a table
    of the physical system.
    ``mesh_table`` names the table the case's mesh came from (``MeshTable.describe()``).
    ``operating_map``: True adds the operating map of ``map_loads`` loads over ``table``'s load range
    (default Table 2) with the exact boundary curves (``hypoid report`` does); a dataset of
    :func:`hypoid.analysis.operating_map.operating_map` is drawn as it is (the dashboard's map).
    """

    t0 = time.perf_counter()
    if result is None:
        if not isinstance(case, LoadCase):
            raise ValidationError("case", f"expected a LoadCase (or result=), got {type(case).__name__}")
        result = sweep(case, frequencies, direction=direction, method=method, settings=settings)
    elif not isinstance(result, SweepResult):
        raise ValidationError("result", f"expected a SweepResult, got {type(result).__name__}")
    case, settings = result.case, result.settings
    display = result.display_units(units, system)
    if jumps is None:
        jumps = find_jumps(result, refine=refine)
    phys = display.system if display.is_physical else None
    title = title or (f"hypoid case report: Tp {case.tp:g}, ζ {case.zeta:g}"
                      + (f" ({phys.torque:.1f} N·m)" if phys is not None else ""))
    doc = OfflineDocument(title)
    doc.heading(title, level=1)
    verdict, _ = verdict_text(jumps, display)
    doc.raw(f'<p class="verdict">{_html.escape(verdict)}</p>')
    doc.text("Interactive plots: drag to pan, scroll to zoom (the two spectra share their frequency axis), "
             "hover a marker for its values; the toolbar's reset restores the view. "
             + ("Quantities are in physical units of the gear pair below: mesh frequency in Hz (pinion speed "
                "in the hover), forces in N, transmission error in µm, time in ms; the computation is the "
                "dimensionless model's (docs/model.md)." if phys is not None else
                "Quantities are dimensionless (docs/model.md, \"Dimensionless equation\"): frequency ω/ωn, "
                "force in units of the mesh stiffness times half the backlash."), css="note")

    doc.heading("Parameters", anchor="parameters")
    scalars, harmonics = parameter_rows(case)
    doc.table(["quantity", "value"], [[k, fmt(v) if isinstance(v, float) else v] for k, v in scalars],
              caption="Load case")
    if phys is not None:
        doc.table(["quantity", "value"], system_rows(phys), caption="Physical gear pair (SI)")
    doc.table(["series", "harmonic", "amplitude", "phase (rad)", "phase (× π)"],
              [[q, n, fmt(a, 4), fmt(ph, 4), fmt(pp, 3)] for q, n, a, ph, pp in harmonics],
              caption="Mesh harmonics: x(t) = 1 + Σ aₙ cos(n ω t + φₙ) (e(t) = Σ aₙ cos(n ω t + φₙ))")

    doc.heading("Frequency response", anchor="spectra")
    doc.text("Up sweep: solid line and ● markers; down sweep: dotted line and ▲ markers; markers "
             "coloured by impact type. Dashed: Fs. Shaded: hysteresis (up and down differ); "
             "dash-dot: located jumps.", css="note")
    spectrum_pair(doc, result, jumps, units=display)
    counts = impact_counts(result)
    present = [t for t in ImpactType if any(c[t.name] for c in counts.values())]
    doc.table(["type", "meaning"] + [f"{d} points" for d in result.directions],
              [[t.name, t.description] + [counts[d][t.name] for d in result.directions] for t in present],
              caption="Impact types in this sweep")
    flagged = flagged_rows(result)
    if flagged:
        doc.table(["branch", "ω/ωn", "status", "Fd STD", "Fd mean"], flagged,
                  caption=f"Flagged points ({len(flagged)}): hollow grey markers above; not a steady response")

    add_bifurcation_diagram(doc, result, display)

    doc.heading("Boundary verdict and jumps", anchor="jumps")
    doc.table(["criterion", "value"], [
        ["max Fd STD / Fs", fmt(jumps.max_std_over_fs, 3)],
        ["STD > Fs somewhere (jump expected)", "yes" if jumps.criterion_jump else "no"],
        ["frequencies with STD > Fs", _spans(jumps.criterion_frequencies)],
        ["jumps located", len(jumps.jumps)],
        ["criterion agrees with the jumps found", "yes" if jumps.criterion_agrees else "no"],
        ["teeth lose contact somewhere", "yes" if jumps.contact_loss else "no"],
        ["hysteresis (up ≠ down), ω/ωn", ", ".join(f"{a:.4f}–{b:.4f}" for a, b in jumps.hysteresis) or "none"],
    ], caption="Wang & Lim's boundary: a jump appears where the dynamic mesh force (STD) exceeds Fs")
    if jumps.jumps:
        doc.table(["branch", "located ω/ωn", *(["located (Hz)"] if phys is not None else []), "grid interval",
                   "kind", "Fd STD before → after", "impact before → after"], jump_rows(jumps, display),
                  caption=f"Jumps (located to |Δω| ≤ {jumps.tol:g})" if jumps.refined
                  else "Jumps (judged on the grid, not located)")
    else:
        doc.text("No jump in this sweep.")

    from hypoid.reporting.boundary import add_exact_section

    add_exact_section(doc, [(case, jumps)])

    map_ds = None
    if operating_map is not False and operating_map is not None:
        from hypoid.reporting.map_report import add_map_section, report_map

        map_ds = (report_map(case, result.frequency, settings, map_loads, table) if operating_map is True
                  else operating_map)
        add_map_section(doc, map_ds, case, display)

    doc.heading("Impact types: time histories and phase planes", anchor="impacts")
    doc.text("Shaded: the backlash zone |p| < 1, where the teeth are apart and Fd = 0.", css="note")
    sims = add_impact_gallery(doc, result, units=display)

    seconds = time.perf_counter() - t0
    doc.heading("Provenance", anchor="provenance")
    provenance = provenance_rows(settings, result.frequency, result.directions, seconds, command)
    if mesh_table:
        provenance.insert(-1, ["mesh table", mesh_table])
    doc.table(["item", "value"], provenance)
    s = result.summary()
    doc.data("hypoid-report", {
        "kind": "case", "version": __version__, "case": case.to_dict(), "settings": settings.to_dict(),
        "summary": s, "jumps": jumps.to_dict(), "criterion_agrees": bool(jumps.criterion_agrees),
        "impact_counts": counts, "units": display.kind, "system": None if phys is None else phys.to_dict(),
        "mesh_table": mesh_table,
        "operating_map": None if map_ds is None else {
            "loads": [float(x) for x in map_ds["tp"].values], "frequencies": int(map_ds.sizes["frequency"]),
            "critical_load": _finite(map_ds.attrs.get("critical_load")),
            "grazing_load": _finite(map_ds.attrs.get("grazing_load"))},
        "representatives": [{"type": t.name, "branch": b, "w": float(sim.w)} for t, b, sim in sims],
        "frequency": {"min": float(result.frequency[0]), "max": float(result.frequency[-1]),
                      "points": int(result.frequency.size)}})
    page = doc.render()
    if path is not None:
        Path(path).write_text(page, encoding="utf-8")
    return page


def report_file(result: SweepResult, jumps=None, units=None, system=None,
                mesh_table: str | None = None, operating_map=False) -> io.BytesIO:
    """The case report of a finished sweep as an in-memory file (a ``FileDownload`` callback);
    ``jumps`` (the dashboard's refined analysis) and ``operating_map`` (its map dataset) are reused
    when given; ``units`` / ``system`` as for :func:`case_report`."""
    return io.BytesIO(case_report(result=result, jumps=jumps, units=units, system=system,
                                  mesh_table=mesh_table, operating_map=operating_map).encode("utf-8"))


def report_filename(result: SweepResult) -> str:
    a = result.dataset.attrs
    return f"hypoid_report_tp{float(a['tp']):g}_zeta{float(a['zeta']):g}.html"


def _finite(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _spans(ws: list[float]) -> str:
    """Grid frequencies as contiguous ranges (``0.93–1.01, 1.50``)."""
    if not ws:
        return "none"
    ws = sorted(ws)
    step = min((b - a for a, b in zip(ws, ws[1:])), default=0.0)
    out, start, prev = [], ws[0], ws[0]
    for w in ws[1:]:
        if w - prev > 1.5 * step:
            out.append((start, prev))
            start = w
        prev = w
    out.append((start, prev))
    return ", ".join(f"{a:.2f}" if a == b else f"{a:.2f}–{b:.2f}" for a, b in out)


__all__ = ["case_report", "report_file", "report_filename", "representative_simulations", "spectrum_figure",
           "versions"]
