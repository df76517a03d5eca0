"""``hypoid serve``: the dashboard on a Panel server, with safe defaults.

- Binds 127.0.0.1 unless told otherwise; bound to any other address it refuses to start
  until the websocket origins (the host names clients will use) are given explicitly.
- Sweeps run on Panel's thread pool (``config.nthreads``), so one user's sweep does not block
  the event loop for the others.
- Sessions whose browser tab is gone are discarded after ``--unused-session-lifetime`` ms
  (checked every ``--check-unused-sessions`` ms); each dashboard drops its state when its
  session is destroyed, and memory the interpreter freed is handed back to the OS then.
  Shared caches are bounded (``components.compute.CACHE_ITEMS``).
- A request above ``--max-work`` (points x transient periods) is refused in the page; an operating
  map may cost 48 such sweeps (its finer levels are skipped beyond that, a map is refused below).
- ``--scheduler tcp://host:8786`` (or ``HYPOID_SCHEDULER``) sends the operating map's rows to a
  dask.distributed cluster; the page says where they run.
- A websocket message above ``--max-message-size`` (default 4 MiB; Bokeh's default is 20 MB) is
  refused by Tornado from its header, before its body is read: the connection is closed (the
  page says the connection was lost), the server goes on.  The largest message a session sends
  is a mesh-table upload, base64 of at most ``hypoid.model.tables.MAX_TABLE_BYTES`` (1 MB: 1.33 MB
  sent); the dashboard's other messages are below 1 kB (the largest the server sends, the first
  document, ~0.2 MB, is not limited by this).
- Writes no files: downloads and reports are built in memory.
- ``GET /hypoid/status`` answers ``{"sessions": N, "dashboards": D, "max_work": W}`` (D: dashboard
  objects still in memory; 0 once every session is discarded) for monitoring and tests.
"""
from __future__ import annotations

import ipaddress
import json
import logging
import re

from hypoid.cli.options import UsageError, subcommand
from hypoid.model.errors import ValidationError
from hypoid.model.tables import MAX_TABLE_BYTES

DEFAULT_PORT = 5006
#: Bokeh's defaults are 17 s / 15 s; closed tabs are released a bit sooner here.
CHECK_UNUSED_MS = 5000
UNUSED_LIFETIME_MS = 10000
STATUS_PATH = "/hypoid/status"
#: Websocket message limit (bytes): three times a maximal table upload's message.
DEFAULT_MAX_MESSAGE = 4 * 2**20
#: Below this a legitimate table upload (1.33 MB at the table limit) would close its session.
MIN_MAX_MESSAGE = 2 * MAX_TABLE_BYTES
_SIZE = re.compile(r"^(\d+(?:\.\d+)?)\s*(|k|kB|KiB|M|MB|MiB)$")
_SIZE_UNITS = {"": 1, "k": 10**3, "kB": 10**3, "KiB": 2**10, "M": 10**6, "MB": 10**6, "MiB": 2**20}
DISCONNECTED = ("Connection to the server lost (a restart, the network, or a message above the server's size "
                "limit, such as a file far over the 1 MB table limit). Reload the page to go on.")
_ORIGIN = re.compile(r"^[A-Za-z0-9.\-\[\]:*]+(:\d{1,5})?$")


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise UsageError(f"hypoid serve: --port: not an integer: {text!r}") from None
    if not 0 <= port <= 65535:
        raise UsageError(f"hypoid serve: --port: {port} is outside 0..65535 (0 picks a free port)")
    return port


def _milliseconds(flag: str, text: str, low: int = 100) -> int:
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"hypoid serve: {flag}: not an integer number of milliseconds: {text!r}") from None
    if not low <= value <= 86_400_000:
        raise UsageError(f"hypoid serve: {flag}: {value} is outside {low}..86400000 ms")
    return value


def _bytes(flag: str, text: str) -> int:
    """A size in bytes: ``4194304``, ``4MiB``, ``4MB`` (10^6), ``3000kB``; within MIN_MAX_MESSAGE..1 GiB."""
    m = _SIZE.match(text.strip())
    if not m:
        raise UsageError(f"hypoid serve: {flag}: expected a size in bytes such as 4194304, 4MiB or 4MB, got {text!r}")
    value = int(float(m.group(1)) * _SIZE_UNITS[m.group(2)])
    if not MIN_MAX_MESSAGE <= value <= 2**30:
        raise UsageError(f"hypoid serve: {flag}: {value} bytes is outside {MIN_MAX_MESSAGE}..{2**30} (a "
                         f"{MAX_TABLE_BYTES // 10**6} MB table upload needs about 1.4 MB)")
    return value


def is_loopback(address: str) -> bool:
    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address.strip("[]")).is_loopback
    except ValueError:
        return False


def check_args(args) -> tuple[int, str, list[str]]:
    """Validated (port, address, websocket origins); a bad value is a one-line UsageError."""
    port = _port(args.port)
    address = args.address.strip()
    if not address or any(c.isspace() for c in address):
        raise UsageError(f"hypoid serve: --address: invalid address {args.address!r}")
    origins = []
    for origin in args.allow_websocket_origin or []:
        if not _ORIGIN.match(origin):
            raise UsageError(f"hypoid serve: --allow-websocket-origin: expected HOST[:PORT], got {origin!r}")
        origins.append(origin)
    if not origins:
        if not is_loopback(address):
            raise UsageError(f"hypoid serve: --address {address} is reachable from other machines: give "
                             "--allow-websocket-origin HOST[:PORT] for each name clients will use")
        origins = [f"{address}:{port}", f"localhost:{port}"] if port else None
    return port, address, origins


def _max_work(args) -> int:
    from hypoid.components.compute import parse_work_limit, work_limit

    try:
        if args.max_work is not None:
            return parse_work_limit(args.max_work, "--max-work")
        return work_limit()  # HYPOID_MAX_WORK or the default
    except ValidationError as err:  # names the flag or the variable
        raise UsageError(f"hypoid serve: {err}") from None


def _scheduler(text: str) -> str:
    """A dask scheduler address (``tcp://host:8786``, ``tls://…``, ``inproc://…``)."""
    text = text.strip()
    if not re.match(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+$", text):
        raise UsageError(f"hypoid serve: --scheduler: expected an address such as tcp://host:8786, got {text!r}")
    return text


def status_handler():
    from tornado.web import RequestHandler

    from hypoid.components import compute, lifecycle

    class StatusHandler(RequestHandler):
        def get(self):
            app = self.application  # the BokehTornado application
            n = sum(len(app.get_sessions(path)) for path in app.app_paths)
            self.set_header("Content-Type", "application/json")
            self.set_header("Cache-Control", "no-store")
            self.write(json.dumps({"sessions": n, "dashboards": lifecycle.live_count(),
                                   "max_work": compute.work_limit()}))

    return StatusHandler


class ClosedTabFilter(logging.Filter):
    """Drop asyncio's "Task exception was never retrieved" for a write to a closed websocket.

    When a tab closes while the server is pushing an update to it, tornado's write task fails
    with ``WebSocketClosedError`` and nobody awaits it; that is a client leaving, not a server
    error, and it would bury real errors in the log.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        from tornado.iostream import StreamClosedError
        from tornado.websocket import WebSocketClosedError

        exc = record.exc_info[1] if record.exc_info else None
        return not isinstance(exc, (WebSocketClosedError, StreamClosedError))


def keep_query_record(record: logging.LogRecord) -> bool:
    """False for Panel's "Could not parse value ... of query parameter" warning: the dashboard
    reads the URL itself and names such a value in the page; logged, it would only copy whatever
    text a visitor put in a URL (twice per session) into the server's log."""
    return not record.getMessage().startswith("Could not parse value")


def tolerate_detached_connections() -> None:
    """A websocket that closes after its session was discarded is a client leaving, not an error.

    Under load a tab's websocket can outlive its session: the unused-session reaper detaches the
    session from the connection (``ServerConnection.detach_session``), then the tab closes and
    Bokeh's ``WSHandler.on_close`` asserts that the connection still has a session, logging an
    "Uncaught exception" traceback; a message the tab sends meanwhile (a PATCH-DOC) hits the same
    assertion in the protocol handler.  For such a connection only the client bookkeeping is left
    to do on close, and its messages are dropped; everything else goes through Bokeh's handlers.
    """
    from bokeh.server.views.ws import WSHandler

    if getattr(WSHandler.on_close, "_hypoid_tolerant", False):
        return
    bokeh_on_close = WSHandler.on_close

    def on_close(self) -> None:
        connection = getattr(self, "connection", None)
        if connection is not None and getattr(connection, "_session", True) is None:
            self.application.client_lost(connection)
            self.connection = None
            return
        bokeh_on_close(self)

    async def _handle(self, message):
        # a message that arrives after its session was detached has no document to apply to;
        # Bokeh's handlers would assert on ``connection.session`` and log a traceback
        connection = getattr(self, "connection", None)
        if connection is not None and getattr(connection, "_session", True) is None:
            return None
        return await bokeh_handle(self, message)

    bokeh_handle = WSHandler._handle
    on_close._hypoid_tolerant = True
    WSHandler.on_close = on_close
    WSHandler._handle = _handle


def cmd_serve(args) -> int:
    port, address, origins = check_args(args)
    check_ms = _milliseconds("--check-unused-sessions", args.check_unused_sessions)
    lifetime_ms = _milliseconds("--unused-session-lifetime", args.unused_session_lifetime)
    max_work = _max_work(args)
    max_message = _bytes("--max-message-size", args.max_message_size)
    # every argument is checked before any module state changes: a refused invocation (run
    # in-process, as the tests do) must leave the work limit and the scheduler as they were
    scheduler = None if args.scheduler is None else _scheduler(args.scheduler)
    import panel as pn

    from hypoid.components import compute
    from hypoid.components.dashboard import THREADS, Dashboard, ensure_thread_pool

    compute.MAX_WORK = max_work
    if scheduler is not None:
        from hypoid.components import map_runner

        map_runner.SCHEDULER = scheduler
    ensure_thread_pool(THREADS)
    tolerate_detached_connections()
    logging.getLogger("asyncio").addFilter(ClosedTabFilter())
    logging.getLogger("panel.util").addFilter(keep_query_record)
    # a toast when the websocket closes, e.g. on a message above --max-message-size: the page
    # would otherwise just stop answering
    pn.config.disconnect_notification = DISCONNECTED

    from hypoid.components.lifecycle import release_memory_soon

    def app():
        pn.state.on_session_destroyed(lambda session_context: release_memory_soon())
        return Dashboard().template()

    try:
        pn.serve(app, port=port, address=address, websocket_origin=origins, show=args.show,
                 title="hypoid dashboard", threaded=False, check_unused_sessions_milliseconds=check_ms,
                 unused_session_lifetime_milliseconds=lifetime_ms, websocket_max_message_size=max_message,
                 extra_patterns=[(STATUS_PATH, status_handler())])
    except OSError as err:  # e.g. port in use: one line, exit 2
        raise UsageError(f"hypoid serve: cannot listen on {address}:{port}: {err.strerror or err}") from None
    return 0


def register(sub) -> None:
    p = subcommand(sub, "serve", cmd_serve, "open the dashboard (Panel server)")
    p.add_argument("--port", default=str(DEFAULT_PORT), metavar="P", help=f"port (default {DEFAULT_PORT}; 0: any free port)")
    p.add_argument("--address", default="127.0.0.1", metavar="A",
                   help="address to listen on (default 127.0.0.1; any other needs --allow-websocket-origin)")
    p.add_argument("--allow-websocket-origin", action="append", metavar="O",
                   help="allowed websocket origin HOST[:PORT] (repeatable; default this address and localhost)")
    p.add_argument("--max-work", metavar="W", default=None,
                   help="refuse a sweep of more than W points x transient periods "
                        "(default ${HYPOID_MAX_WORK} or 1000000)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the operating map's rows on this dask.distributed scheduler, e.g. tcp://host:8786 "
                        "(default ${HYPOID_SCHEDULER}, else this machine's cores)")
    p.add_argument("--max-message-size", default=str(DEFAULT_MAX_MESSAGE), metavar="BYTES",
                   help=f"close a connection sending a larger websocket message (default {DEFAULT_MAX_MESSAGE} "
                        f"= 4MiB; also 4MB, 3MiB; at least {MIN_MAX_MESSAGE}: a 1 MB table upload is 1.33 MB)")
    p.add_argument("--check-unused-sessions", default=str(CHECK_UNUSED_MS), metavar="MS",
                   help=f"how often to look for closed sessions (default {CHECK_UNUSED_MS} ms)")
    p.add_argument("--unused-session-lifetime", default=str(UNUSED_LIFETIME_MS), metavar="MS",
                   help=f"discard a session this long after its last tab closed (default {UNUSED_LIFETIME_MS} ms)")
    p.add_argument("--show", action="store_true", help="open a browser tab")
