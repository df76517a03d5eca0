"""``hypoid serve``: the dashboard on a local Panel server."""
from __future__ import annotations

import re

from .cli import UsageError

DEFAULT_PORT = 5006
_ORIGIN = re.compile(r"^[A-Za-z0-9.\-\[\]:*]+(:\d{1,5})?$")


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise UsageError(f"hypoid serve: --port: not an integer: {text!r}") from None
    if not 0 <= port <= 65535:
        raise UsageError(f"hypoid serve: --port: {port} is outside 0..65535 (0 picks a free port)")
    return port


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
        origins = [f"{address}:{port}", f"localhost:{port}"] if port else None
    return port, address, origins


def cmd_serve(args) -> int:
    port, address, origins = check_args(args)
    import panel as pn

    from components.dashboard import THREADS, Dashboard, ensure_thread_pool

    ensure_thread_pool(THREADS)

    def app():
        return Dashboard().template()

    try:
        pn.serve(app, port=port, address=address, websocket_origin=origins, show=args.show,
                 title="hypoid dashboard", threaded=False)
    except OSError as err:  # e.g. port in use: one line, exit 2
        raise UsageError(f"hypoid serve: cannot listen on {address}:{port}: {err.strerror or err}") from None
    return 0


def register(sub) -> None:
    p = sub.add_parser("serve", help="open the dashboard (Panel server)")
    p.add_argument("--port", default=str(DEFAULT_PORT), metavar="P", help=f"port (default {DEFAULT_PORT}; 0: any free port)")
    p.add_argument("--address", default="127.0.0.1", metavar="A", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--allow-websocket-origin", action="append", metavar="O",
                   help="allowed websocket origin HOST[:PORT] (repeatable; default this address and localhost)")
    p.add_argument("--show", action="store_true", help="open a browser tab")
    p.set_defaults(func=cmd_serve)
