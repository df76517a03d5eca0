"""Computing the operating map for a dashboard session: progressive, cached by row, latest wins.

A request computes the map at 12 loads over the mesh table's range on every 4th frequency of the
grid (wide cells: the first map appears in about a third of a full level's time), then at 24 and
48 loads on the full grid (:func:`hypoid.analysis.operating_map.refinement_plan`; the loads are
nested, so the 48-load level computes only the 24 loads it adds) in Panel's thread pool, and
applies each finished level as the new map (the figure keeps its zoom).  Rows (one load's up/down
sweep on one grid) are kept in a bounded cache shared by the server's sessions and keyed by
everything that determines them, so a refinement, a return to earlier parameters, or a change that
leaves the rows alone (the load itself, for a mesh that follows the table) recomputes nothing (the
coarse level's thin rows are cached too, so a return shows every level at once).  A newer request,
or the end of the session, cancels the work in flight at its next row
(:class:`components.latest.LatestWins`).

Rows run on the local cores, or on a dask.distributed cluster when a scheduler is given
(``hypoid serve --scheduler tcp://host:8786`` or ``HYPOID_SCHEDULER``), through the study backends
(:func:`hypoid.studies.make_backend`).  The work limit counts the map's points: a level is computed
only while its points x transient periods stay within :data:`MAP_WORK_FACTOR` times the sweep limit
(:func:`components.compute.work_limit`); a refused map says so and the last one stays.

After the finest level the exact boundary curves of the case (grazing, folds, cusp, critical
load) are computed once per map (seconds to a minute) and overlaid; a newer request stops them at
their next continuation step, as it stops the rows.
"""
from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict

import param

import hypoid
from hypoid.analysis.exact_boundary import ParameterPath, boundary_curves
from hypoid.analysis.operating_map import (REFINEMENT_LOADS, attach_boundary, boundary_of, operating_map,
                                           refinement_plan)
from hypoid.solve.settings import resolve_settings

from .compute import work_limit
from .latest import LatestWins
from .parameters import case_from_key, table_of

#: A map may cost this many sweeps of the largest size a sweep request may have (48 loads).
MAP_WORK_FACTOR = REFINEMENT_LOADS[-1]
#: Rows kept (each ~5 kB at the default grid): 40 maps of 48 loads.
ROW_CACHE_ITEMS = 2000
BOUNDARY_CACHE_ITEMS = 16
#: Seconds between two progress reports of the rows (each redraws the map's title).
PROGRESS_INTERVAL = 1.0
#: The dask scheduler the rows go to (``hypoid serve --scheduler``); None: the environment, then local.
SCHEDULER: str | None = None
ENV_SCHEDULER = "HYPOID_SCHEDULER"


class BoundedCache:
    """A thread-safe LRU mapping (``get`` / ``[key] = value``), shared by all sessions."""

    def __init__(self, max_items: int):
        self.max_items = max_items
        self._data: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key, default=None):
        with self._lock:
            if key not in self._data:
                return default
            self._data.move_to_end(key)
            return self._data[key]

    def __setitem__(self, key, value) -> None:
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.max_items:
                self._data.popitem(last=False)

    def __len__(self) -> int:
        return len(self._data)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()


ROWS = BoundedCache(ROW_CACHE_ITEMS)
BOUNDARIES = BoundedCache(BOUNDARY_CACHE_ITEMS)
_MISSING = object()
_client_lock = threading.Lock()
_clients: dict = {}


def scheduler_address() -> str | None:
    return SCHEDULER or os.environ.get(ENV_SCHEDULER) or None


def map_backend():
    """Where the rows run: (backend, description).  One dask client per scheduler and process."""
    from hypoid.studies.backends import make_backend

    address = scheduler_address()
    if address is None:
        n = os.cpu_count() or 1
        return make_backend("local", workers=n), f"this machine ({n} cores)"
    with _client_lock:
        client = _clients.get(address)
        if client is None or client.status != "running":
            from distributed import Client

            client = _clients[address] = Client(address, timeout=30)
    n = len(client.scheduler_info().get("workers", {}))
    return make_backend("dask", client=client), f"the dask cluster at {address} ({n} workers)"


def map_key(key: tuple) -> tuple:
    """What a dashboard run key's map depends on: with the table's load-dependent mesh not the
    load or the harmonics (they follow the load), with a mesh of its own all of it."""
    path = ParameterPath(case_from_key(key), "tp", table=table_of(key))
    return ("table", *key[1:2], *key[3:]) if path.mode == "table" else ("fixed", *key)


def map_work(key: tuple, loads: int, frequencies: int | None = None) -> int:
    """Points x maximum transient periods of a map of ``loads`` loads on ``frequencies``
    frequencies (None: ``key``'s grid)."""
    n = hypoid.frequency_grid(key[3], key[4], key[5]).size if frequencies is None else int(frequencies)
    return loads * n * 2 * resolve_settings(method=key[6]).max_periods


class MapRunner(param.Parameterized):
    """The operating map of a dashboard session and the machinery producing it."""

    dataset = param.Parameter(default=None, doc="Latest applied map (xarray Dataset) or None")
    boundary = param.Parameter(default=None, doc="Exact boundary of the map (boundary_of dict) or None")
    status = param.String(default="", doc="What the map shows and what is running")
    error = param.String(default="", doc="Why the latest request was refused or failed ('' if none)")
    busy = param.Boolean(default=False)
    done = param.Integer(default=0, doc="Rows done of the level in flight")
    total = param.Integer(default=0, doc="Rows of the level in flight")
    where = param.String(default="", doc="Where the rows run")

    def __init__(self, **params):
        super().__init__(**params)
        self.requests = LatestWins()
        self._map_key = None
        self.key = None

    def request(self, key: tuple, threaded: bool | None = None, force: bool = False) -> None:
        """Compute the map for run key ``key`` unless the current map already is its map."""
        try:
            mkey = map_key(key)
        except hypoid.ValidationError as err:
            self.param.update(error=f"Map not computed — {err}")
            return
        self.key = key
        if mkey == self._map_key and not force:
            return
        ticket = self.requests.issue()
        limit = MAP_WORK_FACTOR * work_limit()
        lo, hi = table_of(key).tp_range
        plan = refinement_plan(lo, hi, hypoid.frequency_grid(key[3], key[4], key[5]))
        levels = [(loads, w) for loads, w in plan if map_work(key, loads.size, w.size) <= limit]
        if not levels:
            self._map_key = None
            self.param.update(busy=False, error=(
                f"Map refused — {REFINEMENT_LOADS[0]} loads × {map_work(key, 1, plan[0][1].size):,} points × "
                "periods each exceed "
                f"this server's work limit for a map ({limit:,} = {MAP_WORK_FACTOR} × {work_limit():,}); choose a "
                "coarser resolution or a narrower frequency range (the map shows the last result)."))
            return
        self._map_key = mkey
        self.param.update(busy=True, error="", done=0, total=levels[0][0].size)
        self.requests.start(lambda: self._execute(key, levels, ticket), threaded)

    def _execute(self, key: tuple, levels: list, ticket: int) -> None:
        current = lambda: self.requests.current(ticket)  # noqa: E731
        try:
            backend, where = map_backend()
            case = case_from_key(key)
            w = hypoid.frequency_grid(key[3], key[4], key[5])
            settings = resolve_settings(method=key[6])
            bkey = (map_key(key), float(w[0]), float(w[-1]))
            self.where = where
            for k, (loads, lw) in enumerate(levels):
                t0 = time.perf_counter()

                shown = [None]  # when the status last changed (None: not yet at this level)

                def progress(done, total, n=loads.size, shown=shown):
                    # The status is the map's title: each change repaints the whole canvas in the
                    # browser (thousands of cells) on the cores the rows need, so it changes at most
                    # every PROGRESS_INTERVAL s, and at a level's first and last report.
                    now = time.perf_counter()
                    if current() and (shown[0] is None or done == total or now - shown[0] >= PROGRESS_INTERVAL):
                        shown[0] = now
                        self.param.update(done=done, total=total,
                                          status=f"computing {n} loads: rows {done}/{total} — on {where}")

                ds = operating_map(case, loads=loads, frequencies=lw, settings=settings, table=table_of(key),
                                   backend=backend, rows=ROWS, progress=progress, cancelled=lambda: not current())
                more = k + 1 < len(levels)
                note = (" · refining…" if more else
                        f" · {REFINEMENT_LOADS[-1]} loads would exceed the work limit"
                        if levels[-1][0].size < REFINEMENT_LOADS[-1] else "")
                grid = f"{lw.size} of {w.size}" if lw.size < w.size else f"{w.size}"
                if not self._apply(ticket, ds, BOUNDARIES.get(bkey, _MISSING),
                                   f"{loads.size} loads × {grid} frequencies "
                                   f"({time.perf_counter() - t0:.1f} s) — on {where}{note}"):
                    return
            if BOUNDARIES.get(bkey, _MISSING) is _MISSING:
                with self.requests.applying(ticket) as ok:
                    if not ok:
                        return
                    self.status += " · exact boundary curves: computing…"
                try:
                    curves = boundary_curves(case, float(w[0]), float(w[-1]), "tp", table=table_of(key),
                                             settings=settings, period_doubling=False,
                                             cancelled=lambda: not current())
                except (hypoid.ValidationError, ValueError) as err:
                    curves = f"exact boundary not computed: {err}"
                if curves is None:  # superseded: a newer request (or the session's end) stopped them
                    return
                BOUNDARIES[bkey] = curves
                self._apply(ticket, self.dataset, curves, self.status.split(" · exact")[0])
        except hypoid.ValidationError as err:
            self._fail(ticket, f"Map not computed — {err}")
        except Exception as err:  # shown in the page, never as a traceback
            self._fail(ticket, f"The map failed: {type(err).__name__}: {err}")
        finally:
            with self.requests.applying(ticket) as ok:
                if ok:
                    self.busy = False

    def _apply(self, ticket: int, ds, curves, status: str) -> bool:
        """Show ``ds`` with ``curves`` (a BoundaryCurves; a str: why there are none; _MISSING:
        not yet) if ``ticket`` is still the latest; False if it is not (or the map was cancelled)."""
        with self.requests.applying(ticket) as ok:
            if not ok or ds is None:
                return False
            boundary = None
            if isinstance(curves, str):
                status += f" · {curves}"
            elif curves is not _MISSING:
                ds = attach_boundary(ds, curves)
                boundary = boundary_of(ds)
                status += " · exact boundary overlaid"
            self.param.update(dataset=ds, boundary=boundary, status=status)
            return True

    def _fail(self, ticket: int, message: str) -> None:
        with self.requests.applying(ticket) as ok:
            if ok:
                self._map_key = None
                self.param.update(error=message, busy=False)

    def close(self) -> None:
        """The session ended: work in flight stops at its next row; the map is released."""
        self.requests.close()
        with self.requests.lock, param.discard_events(self):
            self._map_key = None
            self.param.update(dataset=None, boundary=None, busy=False)

    def netcdf(self) -> bytes:
        """The map shown, as netCDF (what ``hypoid map --regime`` writes, plus the case and curves)."""
        if self.dataset is None:
            raise hypoid.ValidationError("map", "no map computed yet")
        return bytes(self.dataset.to_netcdf(engine="netcdf4"))  # diskless NETCDF4: its bytes, no file written

