"""A tab closing mid-update is not a server error: its unretrieved-task record is dropped."""
from __future__ import annotations

import logging
import sys

import pytest

from tornado.websocket import WebSocketClosedError

from hypoid.components.serve import ClosedTabFilter, keep_query_record


def record_of(exc: BaseException) -> logging.LogRecord:
    try:
        raise exc
    except BaseException:
        return logging.LogRecord("asyncio", logging.ERROR, __file__, 1, "Task exception was never retrieved",
                                 (), sys.exc_info())


def test_closed_websocket_writes_are_dropped_and_real_errors_kept():
    f = ClosedTabFilter()
    assert f.filter(record_of(WebSocketClosedError())) is False
    assert f.filter(record_of(ValueError("a real bug"))) is True
    assert f.filter(logging.LogRecord("asyncio", logging.WARNING, __file__, 1, "plain", (), None)) is True


def test_panels_unparsed_query_warning_is_dropped_and_others_kept():
    def record(msg):
        return logging.LogRecord("panel.util", logging.WARNING, __file__, 1, msg, (), None)

    assert not keep_query_record(record("Could not parse value '[<b>x</b>]' of query parameter k_a. "
                                        "Parameter will be ignored."))
    assert keep_query_record(record("something else"))


def test_a_websocket_closing_after_its_session_was_discarded_logs_no_traceback(monkeypatch):
    """Bokeh's close handler asserts the connection still has its session; the reaper may have
    detached it first (a late websocket under load).  Installed by ``hypoid serve``, the tolerant
    handler only drops the client."""
    from types import SimpleNamespace

    from bokeh.server.connection import ServerConnection
    from bokeh.server.views.ws import WSHandler

    from hypoid.components.serve import tolerate_detached_connections

    monkeypatch.setattr(WSHandler, "on_close", WSHandler.on_close)  # both restored after the test
    monkeypatch.setattr(WSHandler, "_handle", WSHandler._handle)
    session = SimpleNamespace(subscribe=lambda c: None, unsubscribe=lambda c: None,
                              notify_connection_lost=lambda: None)
    connection = ServerConnection(None, None, None, session)
    connection.detach_session()
    lost = []
    handler = SimpleNamespace(connection=connection, close_code=1001, close_reason=None,
                              application=SimpleNamespace(client_lost=lost.append))
    with pytest.raises(AssertionError):  # Bokeh's own handler
        WSHandler.on_close(handler)
    tolerate_detached_connections()
    WSHandler.on_close(handler)
    assert lost == [connection] and handler.connection is None
    # a connection with its session still goes through Bokeh's handler: notified, then dropped
    notified = []
    live = ServerConnection(None, None, None, SimpleNamespace(subscribe=lambda c: None, unsubscribe=lambda c: None,
                                                              notify_connection_lost=lambda: notified.append(1)))
    handler.connection = live
    WSHandler.on_close(handler)
    assert notified == [1] and lost == [connection, live]


def test_a_message_on_a_detached_connection_is_dropped_not_a_traceback(monkeypatch):
    """A PATCH-DOC that a tab sends after the reaper detached its session: Bokeh's handlers read
    ``connection.session`` and assert (the traceback a full run logged); the tolerant handler drops
    the message, and a live connection's messages still reach Bokeh's handler."""
    import asyncio
    from types import SimpleNamespace

    from bokeh.server.connection import ServerConnection
    from bokeh.server.views.ws import WSHandler

    from hypoid.components.serve import tolerate_detached_connections

    monkeypatch.setattr(WSHandler, "on_close", WSHandler.on_close)  # both restored after the test
    monkeypatch.setattr(WSHandler, "_handle", WSHandler._handle)
    seen = []

    async def handle(message, connection):  # as Bokeh's message handlers do
        seen.append((message, connection.session))
        return None

    def session():
        return SimpleNamespace(subscribe=lambda c: None, unsubscribe=lambda c: None)

    detached = ServerConnection(None, None, None, session())
    detached.detach_session()
    ws = SimpleNamespace(connection=detached, handler=SimpleNamespace(handle=handle))
    with pytest.raises(AssertionError):  # Bokeh's own path
        asyncio.run(WSHandler._handle(ws, "patch"))
    tolerate_detached_connections()
    assert asyncio.run(WSHandler._handle(ws, "patch")) is None and seen == []
    live_session = session()
    ws.connection = ServerConnection(None, None, None, live_session)
    asyncio.run(WSHandler._handle(ws, "patch"))
    assert seen == [("patch", live_session)]
