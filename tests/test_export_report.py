"""The dashboard's "Export report" button: the offline report of exactly the run on screen."""
from __future__ import annotations

import json

import pytest

from hypoid.components.dashboard import Dashboard
from hypoid.reporting.offline import find_references
from helpers import embedded_json


@pytest.fixture(scope="module")
def dash():
    d = Dashboard(sync_url=False)
    d.params.tp = 2.81  # a different case from the default: the export must follow the screen
    return d


def test_export_report_downloads_the_current_run(dash):
    button = dash.downloads.report
    assert button.label == "Export report" and not button.disabled
    assert button.filename == "hypoid_report_tp2.81_zeta0.04.html"
    page = dash.downloads._report().getvalue().decode("utf-8")
    assert find_references(page) == []  # self-contained: works offline
    data = embedded_json(page, "hypoid-report")
    assert data["jumps"] == json.loads(json.dumps(dash.runner.jumps.to_dict()))
    assert data["jumps"]["load"] == pytest.approx(2.81)
    assert len(page) < 4e6
