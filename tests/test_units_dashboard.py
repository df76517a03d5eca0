"""The dashboard's units switch without a browser (issue #8): switching relabels the Bokeh axes and
rescales what is plotted (checked against the API's physical dataset) and never starts a sweep;
a tap on a physical axis selects the right point; the gear-pair inputs; the URL."""
from __future__ import annotations

import math

import numpy as np
import panel as pn
import pytest
from bokeh.models import Plot
from panel.io.location import Location

import hypoid
from hypoid.components import compute
from hypoid.components.dashboard import Dashboard
from hypoid.components.units_controls import DisplaySettings
from hypoid.components.url import UrlState
from hypoid.model.units import PhysicalSystem

OMEGA_N = PhysicalSystem.table1().omega_n
HZ = OMEGA_N / (2 * math.pi)


@pytest.fixture(autouse=True)
def _reset_panel_state():
    yield
    pn.state.reset()


@pytest.fixture
def dash(monkeypatch):
    """A dashboard whose sweeps are counted (``dash.sweeps``) once it has opened."""
    d = Dashboard(sync_url=False)
    d.sweeps = []
    real = compute.cached_sweep

    def counting(key, progress=None):
        d.sweeps.append(key)
        return real(key, progress)

    monkeypatch.setattr(compute, "cached_sweep", counting)
    return d


def _axis_labels(root) -> list[tuple[str, str]]:
    return [(p.xaxis[0].axis_label, p.yaxis[0].axis_label) for p in root.select({"type": Plot})]


def test_switching_units_relabels_and_rescales_the_spectra_without_a_sweep(dash):
    run = dash.runner.run
    result = run.result
    before = {v: dash.spectra.plotted(v) for v in ("fd_std", "fd_mean")}
    dash.display.units = "physical"
    assert dash.runner.run is run and dash.sweeps == []  # nothing recomputed
    ref = result.to_physical(PhysicalSystem.table1())
    for var in ("fd_std", "fd_mean"):
        fig = dash.spectra.figures[var].figure
        assert fig.xaxis[0].axis_label == "mesh frequency (Hz)"
        assert fig.yaxis[0].axis_label == ("Fd STD (N)" if var == "fd_std" else "Fd mean (N)")
        shown = dash.spectra.plotted(var)
        for d in ("up", "down"):
            np.testing.assert_allclose(shown["lines"][d]["frequency"], ref["mesh_hz"].values, rtol=1e-12)
            np.testing.assert_allclose(shown["lines"][d]["value"], ref[f"{var}_N"].sel(direction=d).values,
                                       rtol=1e-12)
        up = shown["markers"]["branch"] == "up"
        np.testing.assert_allclose(shown["markers"]["value"][up], ref[f"{var}_N"].sel(direction="up").values,
                                   rtol=1e-12)
        np.testing.assert_allclose(shown["markers"]["rpm"][up], ref["pinion_rpm"].values, rtol=1e-12)
        np.testing.assert_allclose(shown["markers"]["w"][up], result.frequency)
        assert shown["fs"] == pytest.approx(result.fs * 1e4)
        np.testing.assert_allclose(shown["jumps"], np.asarray(before[var]["jumps"]) * HZ, rtol=1e-12)
        np.testing.assert_allclose(shown["hysteresis"]["x0"], np.asarray(before[var]["hysteresis"]["x0"]) * HZ)
        assert shown["selected"]["frequency"] == [pytest.approx(0.95 * HZ)]
    text = dash.verdict.text.object  # the verdict's numbers too (the ratio has no unit)
    assert f"Fs = {result.fs * 1e4:.1f} N" in text and "hysteresis (Hz) " in text
    hover = dash.spectra.figures["fd_std"].hover.tooltips
    assert ("pinion speed (rpm)", "@rpm{0}") in hover and hover[0] == ("mesh frequency (Hz)", "@frequency{0.0}")
    # and back: exactly what was shown before
    dash.display.units = "dimensionless"
    after = dash.spectra.plotted("fd_std")
    assert dash.spectra.figures["fd_std"].figure.xaxis[0].axis_label == "ω/ωn (–)"
    np.testing.assert_array_equal(after["markers"]["value"], before["fd_std"]["markers"]["value"])
    np.testing.assert_array_equal(after["markers"]["frequency"], before["fd_std"]["markers"]["frequency"])
    assert dash.sweeps == []


def test_a_zoomed_spectrum_keeps_its_view_across_a_units_switch(dash):
    """After a zoom BokehJS no longer fits the ranges to the data; the view is carried over."""
    std, mean = (dash.spectra.figures[v].figure for v in ("fd_std", "fd_mean"))
    assert std.x_range is mean.x_range  # one shared frequency axis, rescaled once
    std.x_range.update(start=0.9, end=1.1)  # as the browser syncs a box zoom
    std.y_range.update(start=0.01, end=0.2)
    mean.y_range.update(start=0.5, end=1.5)
    dash.display.units = "physical"
    assert (std.x_range.start, std.x_range.end) == (pytest.approx(0.9 * HZ, rel=1e-12), pytest.approx(1.1 * HZ, rel=1e-12))
    assert (std.y_range.start, std.y_range.end) == (pytest.approx(100.0, rel=1e-12), pytest.approx(2000.0, rel=1e-12))
    assert (mean.y_range.start, mean.y_range.end) == (pytest.approx(5e3, rel=1e-12), pytest.approx(1.5e4, rel=1e-12))
    dash.display.units = "dimensionless"
    assert (std.x_range.start, std.x_range.end) == (pytest.approx(0.9, rel=1e-12), pytest.approx(1.1, rel=1e-12))
    assert (mean.y_range.start, mean.y_range.end) == (pytest.approx(0.5, rel=1e-12), pytest.approx(1.5, rel=1e-12))
    assert dash.sweeps == []


def test_orbit_hovers_keep_their_digits_in_either_units():
    from hypoid.reporting.spectrum_figure import orbit_tooltips
    from hypoid.model.display import DIMENSIONLESS, DisplayUnits

    points, bifs = orbit_tooltips(DIMENSIONLESS)
    assert points[0] == ("ω/ωn (–)", "@w{0.00000}") and bifs[1] == ("ω/ωn (–)", "@w{0.000000}")  # located folds
    points, bifs = orbit_tooltips(DisplayUnits.physical(PhysicalSystem.table1()))
    assert bifs[1] == ("mesh frequency (Hz)", "@w{0.0000}") and bifs[2] == ("Fd STD (N)", "@fd_std{0.0}")


def test_tap_on_a_physical_axis_selects_the_right_point(dash):
    dash.display.units = "physical"
    res = dash.runner.run.result
    pt, up = res.point("down", 0.90), res.point("up", 0.90)
    assert pt["fd_std"] > 2 * up["fd_std"]  # at 0.90 the branches differ (hysteresis)
    # a tap a little off the down-branch point at 0.90 (in Hz and N, as the figure reports it)
    dash.spectra.on_tap(0.902 * HZ, pt["fd_std"] * 1e4 * 0.97, "fd_std")
    assert (dash.selection.branch, dash.selection.w) == ("down", 0.90)
    assert dash.inspector.sim.impact == hypoid.ImpactType.D  # the paper's Figure 9: D at 0.90 down
    text = dash.inspector.text.object
    assert f"{0.90 * HZ:.1f} Hz" in text and f"Fd STD {pt['fd_std'] * 1e4:.1f} N" in text
    # back in the model's units, a tap in model coordinates near the up point picks it
    dash.display.units = "dimensionless"
    dash.spectra.on_tap(0.902, up["fd_std"] * 1.03, "fd_std")
    assert (dash.selection.branch, dash.selection.w) == ("up", 0.90)
    assert dash.sweeps == []


def test_inspector_and_gallery_follow_the_units(dash):
    root = dash.inspector.__panel__().get_root()
    assert ("t (1/ωn)", "p (half backlash b)") in _axis_labels(root)
    sim = dash.inspector.sim
    dash.display.units = "physical"
    labels = _axis_labels(root)
    assert ("t (ms)", "p (µm, dynamic transmission error)") in labels
    assert ("p (µm, dynamic transmission error)", "p′ (m/s)") in labels
    assert ("t (ms)", "Fd (N, dynamic mesh force)") in labels
    assert dash.inspector.sim is sim  # the same time history, redrawn
    p_fig = dash.inspector.figures["p"]
    assert (p_fig.guides[0].bottom, p_fig.guides[0].top) == (-50.0, 50.0)  # the backlash zone |p| < b = 50 µm
    np.testing.assert_allclose(p_fig.source.data["y"], sim.p * 50.0, rtol=1e-12)
    np.testing.assert_allclose(p_fig.source.data["x"], sim.t * 1e3 / OMEGA_N, rtol=1e-12)
    assert p_fig.figure.y_range.end >= float(np.max(sim.p)) * 50.0  # the range moved with the data
    assert dash.inspector.figures["spectrum"].figure.yaxis[0].axis_label == "|Fd| amplitude (N)"
    layout = dash.gallery.build(dash.runner.run, dash.display.current)
    titles = [o.object for o in layout.objects if isinstance(o, pn.pane.Markdown)][1:]
    assert titles and all(" Hz (" in t and " rpm, ω/ωn " in t for t in titles)
    p_pane = layout.objects[2].objects[0]
    assert p_pane.object.xaxis[0].axis_label == "t (ms)"
    assert dash.sweeps == []


def test_gear_pair_inputs_rescale_and_bad_values_are_refused(dash):
    uc = dash.units_controls
    assert "pinion torque **1367.5 N·m**" in uc.info.object  # Table 1 at Tp 2.01
    dash.display.units = "physical"
    uc.inputs["kmm"].value = 4e8  # a stiffer mesh: ωn × √2, force scale × 2
    s = PhysicalSystem.table1(kmm=4e8)
    assert dash.display.current.force.scale == pytest.approx(4e8 * 50e-6)
    shown = dash.spectra.plotted("fd_std")
    np.testing.assert_allclose(shown["lines"]["up"]["frequency"],
                               dash.runner.run.result.frequency * s.omega_n / (2 * math.pi), rtol=1e-12)
    assert f"{s.at_tp(2.01).torque:.1f} N·m" in uc.info.object
    uc.inputs["ip"].value = -0.001
    assert dash.display.pair.ip == 0.002 and uc.inputs["ip"].value == 0.002
    assert "Not applied" in uc.message.object and "ip" in uc.message.object
    uc.inputs["ig"].value = 0.01  # eta of this pair is no longer the table's: said
    assert "this pair has η" in uc.info.object
    assert dash.sweeps == []
    dash.params.tp = 2.81  # a new load: a new sweep, and the torque follows
    assert len(dash.sweeps) == 1
    assert f"{PhysicalSystem.table1(kmm=4e8, ig=0.01).at_tp(2.81).torque:.1f} N·m" in uc.info.object


def test_units_and_the_pair_sync_with_the_url():
    display = DisplaySettings()
    errors = []
    loc = Location(search="?units=physical&kmm=3e8&ip=-1")
    display.sync_url(UrlState(loc, on_error=errors.append))
    assert display.units == "physical" and display.pair.kmm == 3e8 and display.pair.ip == 0.002
    assert errors == [{"ip": -1.0}]  # the bad one alone; the others applied
    assert display.current.force.scale == pytest.approx(3e8 * 50e-6)
    display.units = "dimensionless"
    assert "units=dimensionless" in loc.search


def test_periodic_orbit_overlay_follows_the_units():
    from hypoid.components.parameters import SweepParameters

    d = Dashboard(params=SweepParameters(w_min=0.8, w_max=1.1), sync_url=False)
    d.spectra.orbits.enabled = True  # computed inline here (no server thread pool)
    branches = d.spectra.orbits.branches
    before = d.spectra.figures["fd_std"].plotted_orbits()
    assert len(before["bifurcations"]["w"]) == 2  # the two folds of Tp 2.01
    d.display.units = "physical"
    after = d.spectra.figures["fd_std"].plotted_orbits()
    assert d.spectra.orbits.branches is branches  # not recomputed
    for part in ("stable", "unstable"):
        for x0, x1, y0, y1 in zip(before[part]["xs"], after[part]["xs"], before[part]["ys"], after[part]["ys"]):
            np.testing.assert_allclose(x1, x0 * HZ, rtol=1e-12)
            np.testing.assert_allclose(y1, y0 * 1e4, rtol=1e-12)
    np.testing.assert_allclose(after["bifurcations"]["w"], before["bifurcations"]["w"] * HZ, rtol=1e-12)
    np.testing.assert_allclose(after["bifurcations"]["fd_std"], before["bifurcations"]["fd_std"] * 1e4, rtol=1e-12)
