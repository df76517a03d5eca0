"""A tab closing mid-update is not a server error: its unretrieved-task record is dropped."""
from __future__ import annotations

import logging
import sys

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
