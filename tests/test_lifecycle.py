"""A dashboard whose session ends can be garbage collected (no server needed to see the cycle).

Panel's link registry (``panel.links.Callback.registry``) would keep every dashboard alive through
the callbacks of its editable sliders; the server test measures the memory, these tests pin the
cause and the fix.
"""
from __future__ import annotations

import gc
import weakref

import panel as pn
import pytest
from panel.links import Callback

from hypoid.components.controls import HarmonicControls
from hypoid.components.dashboard import Dashboard
from hypoid.components.lifecycle import release_links
from hypoid.components.parameters import SweepParameters


@pytest.fixture(autouse=True)
def _reset_panel_state():
    yield
    pn.state.reset()


def _registered(viewable) -> int:
    return sum(obj in Callback.registry for obj in viewable.select())


def test_a_destroyed_dashboard_leaves_no_registry_entry_and_is_collected():
    d = Dashboard(sync_url=False)
    registered = _registered(d.__panel__())
    # one text-input callback per editable slider (amplitude and phase of each shown harmonic)
    sliders = 2 * sum(len(h._sliders) for h in d.controls.harmonics.values())
    assert sliders >= 8 and registered >= sliders
    ref = weakref.ref(d)
    d._on_session_destroyed(None)
    assert _registered(d.__panel__()) == 0
    del d
    gc.collect()
    assert ref() is None


def test_without_the_release_the_registry_keeps_the_dashboard():
    """The cause, shown: if this starts failing, Panel no longer leaks and ``release_links``
    can go."""
    d = Dashboard(sync_url=False)
    ref = weakref.ref(d)
    d.runner.close()
    del d
    gc.collect()
    assert ref() is not None
    release_links(ref().__panel__())
    gc.collect()
    assert ref() is None


def test_sliders_replaced_by_a_rebuild_are_released():
    params = SweepParameters()
    h = HarmonicControls(quantity="k", params=params)
    old = [w for pair in h._sliders for w in pair]
    old_inputs = [o for w in old for o in w.select() if o in Callback.registry]
    assert old_inputs  # registered while on the page
    params.add_harmonic("k")
    assert len(h._sliders) == 2
    assert not any(o in Callback.registry for w in old for o in w.select())
    assert _registered(h.__panel__()) == len(old_inputs) * 2  # the new rows are registered
    params.remove_harmonic("k")
    assert _registered(h.__panel__()) == len(old_inputs)
