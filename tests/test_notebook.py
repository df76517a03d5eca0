"""examples/quickstart.ipynb runs top to bottom in a fresh python3 kernel (nbclient); any cell
error fails the test, and the cells produce what they promise (jumps, plots, report, dashboard)."""
from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parent.parent / "examples" / "quickstart.ipynb"


def _text(cell) -> str:
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o.get("text", ""))
        out.extend(str(v) for k, v in o.get("data", {}).items() if k == "text/plain")
    return "".join(out)


def test_quickstart_notebook_executes_without_errors():
    nbformat = pytest.importorskip("nbformat")
    from nbclient import NotebookClient

    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    report = Path(tempfile.gettempdir()) / "hypoid_quickstart_report.html"
    report.unlink(missing_ok=True)
    # raises CellExecutionError (naming the cell and the traceback) if any cell errors
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(o.get("output_type") != "error" for c in code for o in c.get("outputs", []))
    text = "\n".join(_text(c) for c in code)
    assert "criterion agrees: True" in text
    assert "softening at w = 0.93" in text and "softening at w = 0.88" in text  # the Tp 2.01 jumps
    assert "D - double-sided impact" in text  # Fig. 9's w = 0.95 reached sweeping down
    assert report.is_file() and report.stat().st_size > 1e6
    # the HoloViews plots and the dashboard rendered as Bokeh/Panel outputs
    rich = [c for c in code if any("application/vnd.holoviews_exec.v0+json" in o.get("data", {})
                                   for o in c.get("outputs", []))]
    assert len(rich) == 3
    assert "Dashboard" in rich[-1].source
