"""Axis labels of the inspector/gallery time-domain plots name the quantities and units, also
where the overlay's own label options are not applied (the band/zero line comes first)."""
from __future__ import annotations

import holoviews as hv
import pytest

import hypoid
from hypoid.reporting import plots

hv.extension("bokeh", logo=False)

EXPECTED = {"p_history": (plots.T_LABEL, plots.P_LABEL), "fd_history": (plots.T_LABEL, plots.FD_LABEL),
            "phase_plane": (plots.P_LABEL, plots.DP_LABEL)}


@pytest.fixture(scope="module")
def sim():
    return hypoid.simulate(hypoid.LoadCase.from_table(2.01, zeta=0.04), 0.95, periods=2)


def _labels(obj):
    fig = hv.render(obj, backend="bokeh")
    return fig.xaxis.axis_label, fig.yaxis.axis_label


@pytest.mark.parametrize("name", list(EXPECTED))
@pytest.mark.parametrize("with_data", [True, False])
def test_time_domain_axes_are_labelled_in_every_context(name, with_data, sim):
    fn = getattr(plots, name)
    overlay = fn(sim if with_data else None, title="t")
    want = EXPECTED[name]
    assert _labels(overlay) == want
    # every element carries the plot's dimensions (none is the annotations' default x/y)
    for el in overlay:
        assert el.kdims[0].label == want[0]
        assert (el.kdims[1] if len(el.kdims) > 1 else el.vdims[0]).label == want[1]
    # contexts where the overlay's label options are lost: a new overlay of its elements, an
    # overlay extended with another element, a DynamicMap of it, a layout
    assert _labels(hv.Overlay(list(overlay))) == want
    assert _labels(overlay * hv.Curve([], *[hv.Dimension(d) for d in ("a", "b")])) == want
    assert _labels(hv.DynamicMap(lambda: fn(sim if with_data else None)).opts(framewise=True)) == want
    grid = hv.render(hv.Layout([hv.Overlay(list(overlay)), plots.fd_spectrum(sim)]).cols(2))
    fig = grid.children[0][0]  # (plot, row, column)
    assert (fig.xaxis.axis_label, fig.yaxis.axis_label) == want
