"""A dashboard whose session ends can be garbage collected (no server needed to see the cycle).

Panel's link registry (``panel.links.Callback.registry``) would keep every dashboard alive through
the callbacks of its editable sliders; the server test measures the memory, these tests pin the
cause and the fix.
"""
from __future__ import annotations

import gc
import threading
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


# -- a session destroyed while a thread-pool job is in flight ---------------------------------------
def test_a_session_destroyed_under_a_pool_job_gets_no_update_and_logs_no_traceback(monkeypatch):
    """The race behind a traceback once seen in the server log, made deterministic.

    Bokeh destroys a session's document first and runs its session-destroyed hooks after (Panel's
    clean-up, which unregisters the template's busy spinner, and ``SweepRunner.close``).  Here a
    served session's sweep runs on Panel's thread pool, held by an Event until the document is
    destroyed; the destroy is held open (nothing of the hooks has run) until the job is over.  In
    that window the job finishes its sweep and, as Panel does for any session's widget event on
    the pool, flips the server-wide busy state, which sets every registered busy spinner.  Before
    the fix the sweep was applied to the destroyed session's plots and the spinner set on its
    document, and the pool logged the exception (``UnsetValueError`` / ``'DocumentCallbackManager'
    object has no attribute '_change_callbacks'``)."""
    import logging
    import urllib.request
    from functools import partial

    import panel.io.application as pn_application
    from panel.io.state import state

    from dashboard_browser import _wait_listening, free_port
    from hypoid.components import compute
    from hypoid.components.dashboard import ensure_thread_pool
    from hypoid.components.lifecycle import SessionBusyIndicator, session_ended

    records = []

    class Collect(logging.Handler):
        def emit(self, record):
            records.append(record)

    handler = Collect(level=logging.WARNING)
    logging.getLogger().addHandler(handler)
    started, destroyed, job_done = threading.Event(), threading.Event(), threading.Event()
    held = SweepParameters(tp=1.37).key()
    dashboards, docs, templates, seen, shown = [], [], [], {}, []
    real_sweep, real_destroy = compute.cached_sweep, pn_application._destroy_document

    def held_sweep(key, progress=None):
        if key == held:
            started.set()
            assert destroyed.wait(60), "the session was never destroyed"
            seen["ended"] = session_ended(docs[0])
            seen["spinner registered"] = templates[0].busy_indicator in state._indicators
            # a widget event processed on the pool, exactly as Panel's Reactive._change_coroutine does
            widget = pn.widgets.Checkbox()
            widget._events = {"value": True}
            future = state._thread_pool.submit(widget._change_event, docs[0])
            future.add_done_callback(partial(state._handle_future_exception, doc=docs[0]))
            seen["busy event"] = future.exception(60)
        return real_sweep(key, progress)

    def held_destroy(doc, session):
        real_destroy(doc, session)  # the document is gone; none of the session-destroyed hooks ran yet
        destroyed.set()
        assert job_done.wait(60), "the pool job never finished"

    def app():
        d = Dashboard()
        dashboards.append(d)
        docs.append(pn.state.curdoc)
        d.runner.param.watch(lambda e: shown.append(None if e.new is None else e.new.key), ["run"])
        execute = d.runner._execute

        def in_flight(key, ticket, threaded):
            try:
                execute(key, ticket, threaded)
            finally:
                job_done.set()

        d.runner._execute = in_flight
        d.runner.request(held, threaded=True)  # on the pool; held until the session is destroyed
        templates.append(d.template())
        return templates[0]

    monkeypatch.setattr(compute, "cached_sweep", held_sweep)
    monkeypatch.setattr(pn_application, "_destroy_document", held_destroy)
    had_threads = pn.config.nthreads
    ensure_thread_pool()
    port = free_port()
    try:
        pn.serve(app, port=port, address="127.0.0.1", threaded=True, show=False, start=True,
                 websocket_origin=[f"127.0.0.1:{port}"], check_unused_sessions_milliseconds=200,
                 unused_session_lifetime_milliseconds=200)
        _wait_listening(port)
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=60).read()  # a session, never connected
        assert started.wait(60) and destroyed.wait(60) and job_done.wait(60)
        assert seen == {"ended": True, "spinner registered": True, "busy event": None}
        run = dashboards[0].runner.run  # the first (inline) sweep, or None once close() ran
        assert held not in shown and (run is None or run.key != held)  # the late sweep was not shown
        assert isinstance(templates[0].busy_indicator, SessionBusyIndicator)
        state._thread_pool.submit(lambda: None).result(60)  # the done callbacks of earlier jobs ran
    finally:
        logging.getLogger().removeHandler(handler)
        pn.state.reset()
        pn.config.nthreads = had_threads
    problems = [r for r in records if r.exc_info or "Traceback" in r.getMessage()]
    assert problems == [], [f"{r.name}: {r.getMessage()} {r.exc_info and r.exc_info[1]!r}" for r in problems]


def test_the_busy_count_stays_exact_when_pool_threads_change_it_together():
    """Panel's busy count (``state._busy_counter``, ``state.busy``: the page's spinner) is a
    read-modify-write under ``edit_readonly(state)``; pool threads processing events at once lost
    updates (a finished event stayed counted: busy left True), left ``busy`` writable, or found it
    read-only (a traceback in the server log).  With ``ensure_thread_pool``'s lock the count after
    4 threads x 2,000 overlapping add/remove pairs is exactly empty, busy False, the flag restored.
    (Without it this machine ends with busy True and the flag cleared in every run.)"""
    import sys
    import uuid

    from panel.io.state import state

    from hypoid.components.dashboard import ensure_thread_pool

    # (config.nthreads restored at the end: pn.state.reset() after each test here drops Panel's
    # pool but not the setting, and a later served test in this process would find no pool)
    had_threads = pn.config.nthreads
    ensure_thread_pool()
    lock = state._hypoid_busy_lock
    ensure_thread_pool()  # idempotent: the same lock, the methods wrapped once
    assert state._hypoid_busy_lock is lock
    errors, start = [], threading.Barrier(4)

    def events():
        start.wait()
        for _ in range(2000):
            eid = uuid.uuid4().hex
            try:
                state._add_busy_event(eid)
                state._remove_busy_event(eid)
            except Exception as err:  # noqa: BLE001 - any error is the failure
                errors.append(repr(err))

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter can
    try:
        threads = [threading.Thread(target=events) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
        pn.config.nthreads = had_threads
    assert errors == []
    assert state._busy_counter == [] and state.busy is False
    assert state.param["busy"].readonly is True
