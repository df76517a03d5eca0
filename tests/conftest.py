"""Shared fixtures: full default sweeps of the paper's five loads, computed once per session; one
headless Chromium per browser-test module."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import PAPER_LOADS, paper_sweep  # noqa: E402

@pytest.fixture(scope="session")
def sweeps():
    return {tp: paper_sweep(tp) for tp in PAPER_LOADS}


@pytest.fixture
def dashboard():
    """A :class:`components.dashboard.Dashboard` without a server (no URL sync); Panel's global
    state (caches, sessions) is reset afterwards."""
    import panel as pn

    from hypoid.components.dashboard import Dashboard

    yield Dashboard(sync_url=False)
    pn.state.reset()


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium (Playwright) for the module's pages."""
    from playwright.sync_api import sync_playwright

    from dashboard_browser import CHROMIUM_ARGS, chromium_path

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()
