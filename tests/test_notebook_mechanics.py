"""What makes the embedded dashboard work in a notebook, without a browser (fast): Panel's held
document gets the spectra's changes (issue #13: a bare ``unhold`` dispatched them locally, so the
page never changed), the inspector's axes follow a units switch, and the layout and inline
stylesheet hook.  ``tests/test_notebook_ui.py`` checks the same in JupyterLab and Notebook 7."""
from __future__ import annotations

import numpy as np
import panel as pn
import pytest
from bokeh.document import Document
from bokeh.models import GlyphRenderer, ImportedStyleSheet, Plot, UIElement
from panel.io.model import add_to_doc, diff

import hypoid
from hypoid.components import notebook
from hypoid.components.dashboard import Dashboard


@pytest.fixture(autouse=True)
def _reset_panel_state():
    yield
    pn.state.reset()


def _patched_models(msg) -> set[str]:
    """Names of the models a Bokeh patch message changes."""
    names = set()
    for event in msg.content["events"]:
        model = event.get("model")
        if isinstance(model, dict) and "id" in model:
            names.add(model["id"])
    return names


def test_spectra_changes_stay_in_the_held_notebook_document(dashboard):
    """As in a notebook: the document is held (Panel holds it and sends ``diff(doc)`` over the
    comm); a new run must leave the spectra's new data in the held events and the hold on."""
    doc = Document()
    root = dashboard.spectra.__panel__().get_root(doc)
    add_to_doc(root, doc, hold=True)  # what Panel's render_mimebundle does with a notebook output
    diff(doc)  # what the first push sends; the held events start empty
    dashboard.params.zeta = 0.05  # a cheap re-run (~2 s)
    assert doc.callbacks.hold_value == "combine"
    msg = diff(doc)
    assert msg is not None
    markers = root.select_one({"name": "markers-fd_std"})
    assert markers.id in _patched_models(msg)
    expected = hypoid.sweep(hypoid.LoadCase.from_table(2.01, zeta=0.05))
    up = np.array(markers.data["branch"]) == "up"
    np.testing.assert_allclose(np.array(markers.data["value"])[up], expected.branch("up")["fd_std"].values)


def test_spectra_combine_their_changes_when_nothing_holds(dashboard):
    """Nothing holding the document: the two spectra's changes are held while drawn and
    released together, and the document is not left held."""
    doc = Document()
    doc.add_root(dashboard.spectra.__panel__().get_root(doc))
    seen = []
    doc.on_change(lambda event: seen.append(doc.callbacks.hold_value))
    dashboard.params.zeta = 0.05
    assert doc.callbacks.hold_value is None
    assert seen and all(h is None for h in seen)  # dispatched on release, not one by one while held


def _ranges(root) -> list[dict]:
    out = []
    for p in root.select({"type": Plot}):
        ext = {"x": [], "y": []}
        for r in p.renderers:
            if not isinstance(r, GlyphRenderer):
                continue
            for ax in ("x", "y"):
                for prop in (ax, ax + "0", ax + "1"):
                    spec = getattr(r.glyph, prop, None)
                    field = spec.get("field") if isinstance(spec, dict) else spec if isinstance(spec, str) else None
                    if field in r.data_source.data:
                        ext[ax].append(np.asarray(r.data_source.data[field], dtype=float))
        data = {ax: np.concatenate(v) for ax, v in ext.items() if v}
        out.append({"x": (p.x_range.start, p.x_range.end), "y": (p.y_range.start, p.y_range.end), "data": data})
    return out


def test_inspector_ranges_follow_the_units_switch(dashboard):
    doc = Document()
    root = dashboard.inspector.__panel__().get_root(doc)
    doc.add_root(root)
    for units in ("physical", "dimensionless", "physical"):
        dashboard.display.units = units
        plots = _ranges(root)
        # p(t), Fd(t), phase plane, Fd spectrum, and the Poincaré section and the basins of
        # attraction (both empty until requested)
        assert len(plots) == 6
        plots = [p for p in plots if p["data"].get("x") is not None and p["data"]["x"].size]
        assert len(plots) == 4
        for p in plots:
            for ax in ("x", "y"):
                v = p["data"][ax]
                assert p[ax][0] <= v.min() and v.max() <= p[ax][1], (units, ax, p[ax], v.min(), v.max())
    # physical forces are ~1e4 N: the ranges moved with the data
    assert max(p["y"][1] for p in _ranges(root)) > 1e3


def test_verdict_text_keeps_a_readable_width_and_the_buttons_sit_below():
    d = Dashboard(sync_url=False)
    assert d.verdict.text.min_width >= 250
    assert d.main.objects[0] is d.verdict.__panel__()
    assert d.downloads.__panel__() in d.main.objects[1].objects


def test_height_makes_a_compact_scrolling_dashboard():
    d = Dashboard(sync_url=False, height=700)
    row = d.__panel__()
    assert row.height == 700
    assert [c.height for c in row.objects] == [700, 700] and all(c.scroll for c in row.objects)
    with pytest.raises(ValueError):
        Dashboard(sync_url=False, height=50)


def test_inline_stylesheets_hook_embeds_a_rendered_root_and_its_updates(monkeypatch):
    """The hook HoloViews outputs and text updates need: every CDN stylesheet of a rendered
    root links the installed file's text (data: URL), also when a text pane updates; only with
    ``pn.config.inline`` and never in a served session."""
    monkeypatch.setattr(pn.config, "inline", True)
    md = pn.pane.Markdown("text")
    layout = pn.Column(md, pn.widgets.Button(label="b"))
    doc = Document()
    root = layout.get_root(doc)  # not through _repr_mimebundle_: no patch by Panel
    add_to_doc(root, doc, hold=True)

    def urls(r):
        return [s.url for m in r.select({"type": UIElement}) for s in m.stylesheets
                if isinstance(s, ImportedStyleSheet)]

    assert any(u.startswith("https://") for u in urls(root))
    notebook.inline_stylesheets(layout, root, layout)
    assert urls(root) and all(u.startswith("data:text/css;base64,") for u in urls(root))
    md.object = "new text"  # Panel rebuilds the pane's stylesheet list from its cache
    assert all(u.startswith("data:text/css;base64,") for u in urls(root))
    monkeypatch.setattr(pn.config, "inline", False)
    root2 = pn.Column(pn.pane.Markdown("x")).get_root(Document())
    notebook.inline_stylesheets(layout, root2, layout)
    assert any(u.startswith("https://") for u in urls(root2))
