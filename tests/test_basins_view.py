"""The basins view of the dashboard (#18): opened from the inspector where the orbit overlay shows
coexisting stable responses; the image is the engine's basins, checked against an independent
``hypoid basins`` run of the same grid."""
from __future__ import annotations

import subprocess
import threading

import numpy as np
import pytest
import xarray as xr

import hypoid
from hypoid.components.dashboard import Dashboard
from hypoid.components.parameters import SweepParameters
from hypoid.reporting.basins_figure import BasinsFigure, attractor_names

from dashboard_browser import browser_page, chromium_path, only_local, served_dashboard, wait_for_spectra
from dashboard_browser import wait_until

W = 1.84
RANGE = "tp=0.99&w_min=1.7&w_max=2.0"


def _names(ds) -> list[tuple[int, str]]:
    return [(int(ds.n_periods[k]), str(ds.impact.values[k])) for k in range(ds.sizes["attractor"])]


def _cli_basins(tmp_path, ds) -> xr.Dataset:
    """The same grid computed by the CLI in its own process (its own continuation)."""
    out = tmp_path / "ref.nc"
    p0, v0 = ds["p0"].values, ds["v0"].values
    p = subprocess.run(["hypoid", "basins", "--load", "0.99", "--w", str(W), "--grid", str(p0.size),
                        "--p-range", repr(float(p0[0])), repr(float(p0[-1])),
                        "--v-range", repr(float(v0[0])), repr(float(v0[-1])), "--output", str(out)],
                       capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stderr
    return xr.load_dataset(out)


def _same_labels(shown: np.ndarray, shown_names, ref: xr.Dataset) -> None:
    """Labels equal once each attractor is identified by its period and impact type."""
    ref_names = _names(ref)
    assert sorted(shown_names) == sorted(ref_names)
    mapped = shown.copy()
    for k, name in enumerate(shown_names):
        mapped[shown == k] = ref_names.index(name)
    np.testing.assert_array_equal(mapped, ref["basin"].values)


def test_figure_shows_the_labels_the_markers_and_a_legend_with_the_shares():
    atts = hypoid.analysis.basins.find_attractors(hypoid.LoadCase.from_table(0.99), W)
    ds = hypoid.basins(hypoid.LoadCase.from_table(0.99), W, grid=12, attractors=atts)
    fig = BasinsFigure()
    fig.update(ds)
    shown = fig.plotted()
    np.testing.assert_array_equal(shown["labels"], ds["basin"].values)
    names = attractor_names(ds)
    assert [t.split(":")[0] for t in shown["legend"][:len(names)]] == names
    assert sum(float(t.split(": ")[1].rstrip(" %")) for t in shown["legend"]) == pytest.approx(100, abs=0.2)
    assert len(shown["points"]["p"]) == int(ds["n_periods"].sum())
    u = fig.units
    assert fig.figure.xaxis.axis_label == f"initial {u.displacement.quantity}0 ({u.displacement.unit})"
    assert fig.figure.yaxis.axis_label == f"initial {u.velocity.quantity}0 ({u.velocity.unit})"
    physical = hypoid.model.display.DisplayUnits.physical(hypoid.PhysicalSystem())
    fig.set_units(physical)
    assert "µm" in fig.figure.xaxis.axis_label and "m/s" in fig.figure.yaxis.axis_label
    np.testing.assert_allclose(fig.figure.x_range.start, physical.displacement.to_display(
        ds["p0"].values[0] - 0.5 * (ds["p0"].values[1] - ds["p0"].values[0])))


def test_button_only_where_the_overlay_has_coexisting_orbits_and_a_change_cancels():
    d = Dashboard(params=SweepParameters(tp=0.99, w_min=1.7, w_max=2.0), sync_url=False)
    view = d.inspector.basins
    d.selection.w = W
    assert not view.button.visible  # no overlay yet: nothing says two responses coexist
    d.spectra.orbits.enabled = True
    assert view.stable_responses() >= 2 and view.button.visible
    d.selection.w = 1.95  # one stable response there
    assert view.stable_responses() == 1 and not view.button.visible
    d.selection.w = W
    # a request outdated while its cells run stops at the next cell and leaves no image
    started = threading.Event()
    real = view._progress

    def progress(ticket):
        step = real(ticket)

        def hook(n=1):
            started.set()
            d.selection.w = 1.90  # the user moves on while the basins compute
            step(n)
        return hook

    view._progress = progress
    view.request(threaded=False)
    assert started.is_set() and view.result is None and not view.busy
    assert view.done_cells == 0


def test_bad_input_and_failures_are_messages_not_tracebacks(monkeypatch):
    import hypoid.components.basins_view as basins_mod

    d = Dashboard(params=SweepParameters(tp=0.99, w_min=1.7, w_max=2.0), sync_url=False)
    view = d.inspector.basins
    d.selection.w = W
    d.spectra.orbits.enabled = True
    assert view.button.visible

    def bad(*a, **k):
        raise hypoid.ValidationError("grid", "expected at least 2 start states per axis, got 1")

    def broken(*a, **k):
        raise FloatingPointError("overflow in the period map")

    for fake, expected in [(bad, "No basins for this input — grid: expected at least 2 start states per axis, "
                                 "got 1"),
                           (broken, "The basin computation failed: FloatingPointError: overflow in the period "
                                    "map")]:
        monkeypatch.setattr(basins_mod, "basins", fake)
        view.request(threaded=False)
        assert view.status.replace("\\", "") == expected
        assert "Traceback" not in view.status and view.result is None and not view.busy
        assert not view.button.disabled  # the user can try again


@pytest.mark.ui
@pytest.mark.skipif(chromium_path() is None, reason="needs Debian's chromium")
def test_basins_view_in_chromium_matches_the_cli(tmp_path):
    pytest.importorskip("playwright")
    js = """() => { for (const doc of Bokeh.documents) { const m = doc.get_model_by_name('basins-image');
                     if (!m) continue; const d = m.data instanceof Map ? Object.fromEntries(m.data) : m.data;
                     if (!d.image || d.image.length == 0) return null;
                     const img = d.image[0]; const shape = img.shape || null;
                     return {values: Array.from(img), shape: shape ? Array.from(shape) : null}; } return null; }"""
    with served_dashboard() as (url, sessions), browser_page() as page:
        external = only_local(page, url)
        page.goto(url + f"?{RANGE}&w={W}&branch=up", timeout=300_000)
        wait_for_spectra(page, timeout=300)
        d = sessions[-1]
        assert abs(d.selection.w - W) < 1e-9
        assert page.locator(".basins-button").count() == 0 or not page.locator(".basins-button").is_visible()
        page.locator(".orbits-toggle button").click()
        wait_until(lambda: page.locator(".basins-button button").is_visible(), what="basins button", timeout=300)
        page.locator(".basins-button button").click()
        shown = wait_until(lambda: page.evaluate(js), what="basins image", timeout=600)
        ds = d.inspector.basins.result
        n_p, n_v = ds.sizes["p0"], ds.sizes["v0"]
        labels = np.asarray(shown["values"]).reshape(n_v, n_p).T.astype(int)  # Bokeh: rows are p0'
        ref = _cli_basins(tmp_path, ds)
        _same_labels(labels, _names(ds), ref)
        assert len(set(labels.ravel()) - {-1, -2}) >= 2
        wait_until(lambda: page.locator(".basins-view canvas").count() >= 1, what="basins drawn")
        status = wait_until(lambda: (t := page.locator(".basins-status p").first.inner_text()) and "attractors at" in t
                            and t, what="basins status")
        assert f"{ds.sizes['attractor']} attractors at ω/ωn = 1.84" in status
        assert page.errors == [] and external == []
