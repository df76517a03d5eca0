"""Shared fixtures, and where the suite's time goes (keep the whole suite under 20 minutes on 2 cores).

Fixtures here: ``sweeps`` (the paper's five default sweeps, once per session), ``dashboard`` (a
server-less :class:`Dashboard`, Panel's state reset after), ``browser`` (one headless Chromium
per browser-test module; a test opens its own context or page on it).

Results that several modules need are computed once per test process by the cached functions
of ``tests/helpers.py`` -- use them instead of computing the same thing again in a new module:

* ``paper_sweep(tp, zeta=0.04, method="rk4")`` -- the paper's full sweep of one case;
* ``paper_jumps(tp, zeta=0.04)`` -- its refined ``find_jumps``;
* ``paper_branches(tp, w_min, w_max, zeta=0.04, **options)`` -- ``compute_branches`` of a paper
  case (Tp 2.01 over 0.8..1.1 and Tp 0.99 over 1.6..2.1 are used by several modules).

They are shared objects: read them, never modify them.  Costly set-ups belong in module- or
session-scoped fixtures (a served dashboard, a Jupyter server, a dask cluster: see
``tests/test_ui.py``, ``tests/test_notebook_ui.py``, ``tests/test_study.py``); ``--durations=25``
(pyproject's addopts) lists the heaviest tests at the end of every run.

``scripts/test.sh`` runs the suite on two pytest-xdist workers (``--dist loadgroup``): the
modules that drive a real client (Chromium, a Jupyter server, a served dashboard) form one group
and run one after another on one worker, so that no two browser sessions compete for the two
cores, while the numerical modules share the other worker and the gaps.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import PAPER_LOADS, paper_sweep  # noqa: E402

#: Helper modules whose functions only a real-client test uses.
CLIENT_HELPERS = {"dashboard_browser", "jupyter_browser"}


def drives_a_real_client(module) -> bool:
    """Whether a test module uses Chromium, a Jupyter server or a served dashboard."""
    return any(getattr(v, "__module__", None) in CLIENT_HELPERS for v in vars(module).values())


def pytest_collection_modifyitems(config, items):
    for item in items:
        if ("browser" in item.fixturenames or item.get_closest_marker("ui") is not None
                or drives_a_real_client(item.module)):
            item.add_marker(pytest.mark.xdist_group("real-clients"))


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
