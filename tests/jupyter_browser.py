"""Driving notebooks in a real Jupyter client: a Jupyter server on a free loopback port and
JupyterLab / Notebook 7 pages in headless Chromium (Playwright), offline.

The server runs with authentication off, as root if need be (``--allow-root``), in its own
temporary root, config, data and runtime directories, so nothing of the user's Jupyter set-up
takes part.  Both frontends are served by the one server (``/lab/tree/...`` and
``/notebooks/...``).  ``expose_app_in_browser`` publishes the frontend's application object as
``window.jupyterapp`` (the hook JupyterLab's own UI tests use): the tests run commands through it
(``notebook:run-all-cells``, what the Run menu does) and read cell outputs and execution counts
from its notebook model instead of guessing at the DOM.

Every request of the page to a host other than the server is aborted and recorded
(:func:`offline_page`): the tests assert there are none.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import urllib.request
from contextlib import contextmanager
from pathlib import Path

from dashboard_browser import free_port, wait_until

from helpers import stop_process

REPO = Path(__file__).resolve().parent.parent


@contextmanager
def jupyter_server(notebooks: dict[str, Path], timeout: float = 120.0):
    """A Jupyter server (JupyterLab's, which also serves Notebook 7) on 127.0.0.1; ``notebooks``
    maps a path under its fresh root dir to the notebook file copied there.  Kernels import this
    checkout's ``hypoid`` and ``components`` (``PYTHONPATH``).  Yields ``(base_url, root, log)``."""
    tmp = Path(tempfile.mkdtemp(prefix="hypoid-jupyter-"))
    root = tmp / "root"
    for rel, src in notebooks.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, root / rel)
    env = dict(os.environ)
    for name in ("runtime", "config", "data"):
        (tmp / name).mkdir()
    env.update(JUPYTER_RUNTIME_DIR=str(tmp / "runtime"), JUPYTER_CONFIG_DIR=str(tmp / "config"),
               JUPYTER_DATA_DIR=str(tmp / "data"), JUPYTER_PLATFORM_DIRS="1",
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")])))
    port = free_port()
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser", f"--port={port}",
           "--ServerApp.ip=127.0.0.1", "--ServerApp.port_retries=0", "--IdentityProvider.token=",
           "--ServerApp.password=", "--allow-root", f"--ServerApp.root_dir={root}",
           "--LabApp.expose_app_in_browser=True", "--JupyterNotebookApp.expose_app_in_browser=True",
           "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    log = tmp / "server.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, env=env, cwd=root, stdout=out, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}/"

    def up():
        if proc.poll() is not None:
            raise AssertionError(f"the Jupyter server exited:\n{log.read_text()}")
        try:
            with urllib.request.urlopen(base + "api/status", timeout=5) as r:
                return r.status == 200
        except OSError:
            return False

    try:
        wait_until(up, "the Jupyter server", timeout)
        yield base, root, log
    finally:
        stop_process(proc, 30)
        shutil.rmtree(tmp, ignore_errors=True)


def offline_page(browser, base: str, viewport=(1400, 1000)):
    """A new page of ``browser`` that may reach ``base`` only: every other request is aborted
    and its URL appended to ``page.external``; console errors and page errors are collected in
    ``page.errors``."""
    context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]},
                                  accept_downloads=True)
    page = context.new_page()
    page.external, page.errors = [], []

    def route(r):
        url = r.request.url
        if url.startswith(base) or url.startswith(("data:", "blob:")):
            r.continue_()
        else:
            page.external.append(url)
            r.abort()

    context.route("**/*", route)
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    return page


#: JS: the current notebook panel's kernel is connected and idle.
JS_KERNEL_READY = """() => {
  const app = window.jupyterapp; if (!app) return false;
  const w = app.shell.currentWidget;
  if (!w || !w.sessionContext || !w.content || !w.content.widgets) return false;
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.connectionStatus === 'connected' && k.status === 'idle';
}"""

#: JS: every code cell of the current notebook has run (an execution count, none pending) and
#: the kernel is idle.
JS_ALL_RAN = """() => {
  const w = window.jupyterapp.shell.currentWidget;
  const k = w.sessionContext.session.kernel;
  const code = w.content.widgets.filter(c => c.model.type === 'code');
  return k.status === 'idle' && code.every(c => c.model.executionCount !== null
      && !(c.promptNode && c.promptNode.textContent.includes('*')));
}"""

#: JS: the error outputs of the current notebook, as "ename: evalue" strings.
JS_CELL_ERRORS = """() => {
  const w = window.jupyterapp.shell.currentWidget, out = [];
  for (const c of w.content.widgets) {
    if (c.model.type !== 'code') continue;
    for (const o of c.model.outputs.toJSON())
      if (o.output_type === 'error') out.push(o.ename + ': ' + o.evalue);
  }
  return out;
}"""

#: JS: canvases in the page, through every open shadow root (Panel and Bokeh draw in them).
JS_CANVASES = """() => {
  let n = 0;
  const walk = (root) => { for (const e of root.querySelectorAll('*')) {
    if (e.tagName === 'CANVAS') n++;
    if (e.shadowRoot) walk(e.shadowRoot);
  } };
  walk(document);
  return n;
}"""


def open_notebook(page, base: str, rel: str, frontend: str, timeout: float = 120.0) -> None:
    """Open ``rel`` (a path under the server's root) in ``frontend`` ('lab' or 'notebook') and
    wait for its kernel."""
    url = f"{base}lab/tree/{rel}" if frontend == "lab" else f"{base}notebooks/{rel}"
    page.goto(url)
    page.wait_for_function(JS_KERNEL_READY, timeout=timeout * 1000, polling=200)


def run_all_cells(page, timeout: float = 600.0) -> None:
    """Run all cells (the Run menu's command) and wait until every cell has run."""
    page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
    page.wait_for_function(JS_ALL_RAN, timeout=timeout * 1000, polling=250)


def cell_errors(page) -> list[str]:
    return page.evaluate(JS_CELL_ERRORS)


def canvas_count(page) -> int:
    return page.evaluate(JS_CANVASES)
