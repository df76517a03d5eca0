"""The time-domain figures (inspector, gallery, case report): their axes name the quantities and
units with and without data and across a units switch, the guides sit at the backlash in the units
shown, and a redraw edits data and ranges only -- no model references, so a served document is
not re-scanned (the HoloViews panes they replace cost four ~0.2 s re-scans per inspector redraw)."""
from __future__ import annotations

import numpy as np
import pytest
from bokeh.document import Document

import hypoid
from hypoid.model.display import DIMENSIONLESS, DisplayUnits
from hypoid.model.units import PhysicalSystem
from hypoid.reporting import plots
from hypoid.reporting.time_figures import ORDER_LABEL, TimeFigure, history_figures

EXPECTED = {"p": (plots.T_LABEL, plots.P_LABEL), "fd": (plots.T_LABEL, plots.FD_LABEL),
            "phase": (plots.P_LABEL, plots.DP_LABEL), "spectrum": (ORDER_LABEL, plots.AMP_LABEL),
            "section": (plots.P_LABEL, plots.DP_LABEL)}
PHYSICAL = DisplayUnits.physical(PhysicalSystem.table1())


@pytest.fixture(scope="module")
def sim():
    return hypoid.simulate(hypoid.LoadCase.from_table(2.01, zeta=0.04), 0.95, periods=2)


def _labels(f: TimeFigure):
    return f.figure.xaxis[0].axis_label, f.figure.yaxis[0].axis_label


def _shown(kind, sim):
    return hypoid.poincare_section(sim.case, sim.w, points=20) if kind == "section" else sim


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_axes_are_labelled_with_and_without_data_and_follow_the_units(kind, sim):
    f = TimeFigure(kind)
    assert _labels(f) == EXPECTED[kind]  # empty
    f.show(_shown(kind, sim))
    assert _labels(f) == EXPECTED[kind]
    f.set_units(PHYSICAL)
    x, y = _labels(f)
    assert "(" in y and ("ms" in x or "µm" in x or kind == "spectrum") and y != EXPECTED[kind][1]
    assert y.endswith(("µm, dynamic transmission error)", "m/s)", "N, dynamic mesh force)", "(N)"))
    f.set_units(DIMENSIONLESS)
    assert _labels(f) == EXPECTED[kind]


def test_guides_sit_at_the_backlash_and_the_zero_line_in_the_units_shown(sim):
    b_um = PHYSICAL.displacement.scale
    assert b_um == pytest.approx(50.0)  # Table 1: half backlash 50 µm
    p, phase, fd, section = (TimeFigure(k).show(_shown(k, sim)) for k in ("p", "phase", "fd", "section"))
    assert (p.guides[0].bottom, p.guides[0].top) == (-1, 1)
    assert (phase.guides[0].left, phase.guides[0].right) == (-1, 1)
    assert [g.location for g in section.guides] == [-1, 1]
    assert fd.guides[0].location == 0
    for f in (p, phase, section):
        f.set_units(PHYSICAL)
    assert (p.guides[0].bottom, p.guides[0].top) == (-b_um, b_um)
    assert (phase.guides[0].left, phase.guides[0].right) == (-b_um, b_um)
    assert [g.location for g in section.guides] == [-b_um, b_um]


def test_ranges_fit_each_new_response_and_the_spectrum_starts_at_zero(sim):
    f = TimeFigure("p").show(sim)
    small = hypoid.simulate(hypoid.LoadCase.from_table(2.01, zeta=0.04), 0.3, periods=2)  # N1: |p| small
    f.show(small)
    assert f.figure.y_range.start <= small.p.min() < small.p.max() <= f.figure.y_range.end
    assert f.figure.y_range.end - f.figure.y_range.start < 1.2 * np.ptp(small.p)  # not the old orbit's range
    s = TimeFigure("spectrum").show(sim)
    assert s.figure.y_range.start == 0 and s.figure.y_range.end >= max(s.source.data["y"])
    assert (s.figure.x_range.start, s.figure.x_range.end) == (0, 6.0)


def test_redraws_change_no_model_references(sim, monkeypatch):
    doc = Document()
    figs = history_figures(None, "t: ")
    tf = TimeFigure("spectrum")
    for m in (*figs, tf.figure):
        doc.add_root(m)
    scans = []
    monkeypatch.setattr(doc.models, "recompute", lambda: scans.append(1))
    tf.show(sim)
    tf.set_units(PHYSICAL)
    tf.show(None)
    assert scans == []
    assert [m.title.text for m in figs] == ["t: p(t)", "t: Fd(t)", "t: phase plane"]
