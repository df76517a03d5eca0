"""Running sweeps for the dashboard: cached by parameters, off the event loop, latest wins.

:class:`SweepRunner` holds the current result.  ``request(key)`` starts a run; on a Panel server
with ``config.nthreads`` set it goes to Panel's thread pool (the numba kernels release the GIL,
so the event loop stays responsive), elsewhere (a notebook, tests) it runs inline.  Every
request takes a ticket; a finished run is applied only if its ticket is still the newest, under
a lock, so a slow old run can never overwrite a newer result.

A request whose work (points x maximum transient periods per point) exceeds :func:`work_limit`
is refused before it runs, with a message, and the current result stays: one user's huge grid
cannot hold the server's threads for everyone.  The limit is ``MAX_WORK`` if set (``hypoid serve
--max-work``), else the environment variable ``HYPOID_MAX_WORK``, else ``DEFAULT_MAX_WORK``.
"""
from __future__ import annotations

import functools
import os
import threading
import time
from dataclasses import dataclass
from functools import cached_property

import panel as pn
import param
from panel.io.state import set_curdoc

import hypoid
from hypoid.analysis.jumps import find_jumps
from hypoid.solve.settings import resolve_settings

from .latest import LatestWins
from .parameters import KEY_HASH_FUNCS, case_from_key

#: Sweeps kept in memory (each is ~100 kB at the default resolution).
CACHE_ITEMS = 64
#: Default limit of one request's work, points (frequencies x 2 branches) x max transient
#: periods: 1e6 is ~1000 frequencies at the solver's 500 periods (the default sweep is 241k;
#: the finest grid the URL allows, 0.05..4 step 0.001, is 3.95M).
DEFAULT_MAX_WORK = 1_000_000
#: The limit in force when set (``hypoid serve --max-work``); None: environment, then default.
MAX_WORK: int | None = None
ENV_MAX_WORK = "HYPOID_MAX_WORK"


def parse_work_limit(text, what: str = ENV_MAX_WORK) -> int:
    """A positive integer work limit (``1e6`` and ``1_000_000`` accepted), else ValidationError."""
    try:
        value = float(str(text).replace("_", ""))
    except ValueError:
        raise hypoid.ValidationError(what, f"not a number: {text!r}") from None
    if not (value == value and 1 <= value < 1e15 and value == int(value)):
        raise hypoid.ValidationError(what, f"expected a positive integer (points x periods), got {text!r}")
    return int(value)


def work_limit() -> int:
    """The work limit in force (see the module docstring)."""
    if MAX_WORK is not None:
        return MAX_WORK
    env = os.environ.get(ENV_MAX_WORK)
    return parse_work_limit(env) if env else DEFAULT_MAX_WORK


def request_work(key: tuple) -> tuple[int, int, int]:
    """(points, max periods per point, work) of a request; ValidationError for a bad grid."""
    points = hypoid.frequency_grid(key[3], key[4], key[5]).size * 2
    periods = resolve_settings(method=key[6]).max_periods
    return points, periods, points * periods


class _Progress:
    """Progress sink passed to :func:`hypoid.solve.sweep`; excluded from the cache key.

    The sweep reports every 24 points from both branch threads; forwarding each report would
    send ~20 messages per default sweep, so the bar is updated at most every ``INTERVAL`` s."""

    INTERVAL = 0.25

    def __init__(self, runner: "SweepRunner", ticket: int):
        self.runner, self.ticket, self.done = runner, ticket, 0
        self._lock = threading.Lock()
        self._last = time.perf_counter()

    def __call__(self, increment: int) -> None:
        # called from the sweep's worker threads (up and down run concurrently)
        with self._lock:
            self.done += increment
            now = time.perf_counter()
            if now - self._last < self.INTERVAL:
                return
            self._last, done = now, self.done
        if self.runner.requests.current(self.ticket):
            self.runner.progress = done


def _sweep(key: tuple, progress: _Progress | None = None) -> hypoid.SweepResult:
    w_min, w_max, w_step, method = key[3:7]
    case = case_from_key(key)
    w = hypoid.frequency_grid(w_min, w_max, w_step)
    return hypoid.sweep(case, w, direction="both", method=method, progress=progress)


#: The sweep, memoised on the parameter tuple (shared by all sessions of the server).
cached_sweep = pn.cache(_sweep, max_items=CACHE_ITEMS, policy="LRU",
                        hash_funcs={_Progress: lambda _: b"progress", **KEY_HASH_FUNCS})


def _jumps(key: tuple, result: hypoid.SweepResult):
    """Jump analysis of a sweep, refined: grid-only detection flags steep flanks as jumps (8
    candidates at Tp 2.01 against the 2 that survive refinement), so the dashboard pays for
    refinement (jumps located at folds, up and down on two threads: ~70 ms at Tp 2.01, ~0.5 s
    at 0.99 where two jumps are still bisected, measured on the shared machine) but applies it
    after the spectra."""
    return find_jumps(result, refine=True)


cached_jumps = pn.cache(_jumps, max_items=CACHE_ITEMS, policy="LRU",
                        hash_funcs={hypoid.SweepResult: lambda _: b"result", **KEY_HASH_FUNCS})


@dataclass(frozen=True)
class Run:
    """One finished sweep request."""

    key: tuple
    result: hypoid.SweepResult
    seconds: float

    @cached_property
    def case(self) -> hypoid.LoadCase:
        """The case swept, built once per run (the views read it on every slider step; building a
        LoadCase is ~4 ms of param objects).  Shared by the views: copy it to change it."""
        return self.result.case


class SweepRunner(param.Parameterized):
    """The current sweep of a dashboard session and the machinery producing it."""

    run = param.ClassSelector(class_=Run, allow_None=True, doc="Latest applied run")
    jumps = param.Parameter(default=None, doc="Jump analysis of ``run`` (None until located)")
    locating = param.Boolean(default=False, doc="The jump analysis of ``run`` is being computed")
    error = param.String(default="", doc="Message of the latest failed request ('' if none)")
    busy = param.Boolean(default=False, doc="A request is in flight")
    progress = param.Integer(default=0, doc="Points done of the request in flight")
    total = param.Integer(default=1, doc="Points of the request in flight")
    deliver = param.Callable(default=None, doc="""
        Served: how the work that follows a landed request is started on the session's event
        loop, ``deliver(fn)`` (the dashboard's waits for the page's paint of the new spectra,
        see ``components/paint.py``); None: at once.""")

    def __init__(self, **params):
        super().__init__(**params)
        self.requests = LatestWins()
        self._requested_key = None
        self._followers: dict = {}  # after_landing's callables, in order (a dict: each once)

    def request(self, key: tuple, threaded: bool | None = None) -> None:
        """Start a run for ``key`` (a :meth:`SweepParameters.key`); repeated keys are ignored."""
        if key == self._requested_key:
            return
        ticket = self.requests.issue()  # also drops any run still in flight: this request supersedes it
        try:
            n, periods, work = request_work(key)
            limit = work_limit()
        except hypoid.ValidationError:
            n, periods, work, limit = 1, 0, 0, 1
        if work > limit:
            self._requested_key = None  # the same input may be retried (e.g. after a new limit)
            with self.requests.lock:
                self.param.update(busy=False, progress=0, error=(
                    f"Request refused — {n} points × {periods} periods = {work:,} exceeds this server's "
                    f"work limit of {limit:,}; choose a coarser resolution or a narrower frequency range "
                    "(the plots show the last result)."))
                followers = self._take_followers()
            self._call_followers(followers)
            return
        self._requested_key = key
        self.param.update(busy=True, progress=0, total=max(n, 1))
        threaded = self.requests.threaded(threaded)
        self.requests.start(lambda: self._execute(key, ticket, threaded), threaded)

    def _execute(self, key: tuple, ticket: int, threaded: bool = False) -> None:
        """Sweep, apply; then (see :meth:`after_landing`) locate the jumps, apply (each step only
        if still the latest)."""
        t0 = time.perf_counter()
        try:
            result = cached_sweep(key, _Progress(self, ticket))
            run, error = Run(key, result, time.perf_counter() - t0), ""
        except hypoid.ValidationError as err:
            run, error = None, f"Invalid input — {err}"
        except Exception as err:  # shown in the page, never as a traceback
            run, error = None, f"The sweep failed: {type(err).__name__}: {err}"
        with self.requests.applying(ticket) as current:
            if not current:
                return  # a newer request won, or the session's document is gone (close() still to run)
            if run is None:
                self.param.update(error=error, busy=False)
                self._requested_key = None  # allow retrying the same input
            else:
                self.param.update(run=run, jumps=None, locating=True, error="", busy=False, progress=self.total)
            followers = self._take_followers()
        if run is not None:
            followers.append(functools.partial(self._start_locating, key, result, ticket, threaded))
        self._call_followers(followers, now=not threaded)

    def _start_locating(self, key: tuple, result: hypoid.SweepResult, ticket: int, threaded: bool) -> None:
        if self.requests.current(ticket):
            self.requests.start(lambda: self._locate(key, result, ticket), threaded)

    def _locate(self, key: tuple, result: hypoid.SweepResult, ticket: int) -> None:
        try:
            jumps, jerror = cached_jumps(key, result), ""
        except Exception as err:
            jumps, jerror = None, f"Jump analysis failed: {type(err).__name__}: {err}"
        with self.requests.applying(ticket) as current:
            if current:
                self.param.update(jumps=jumps, locating=False, error=jerror)

    def after_landing(self, fn) -> None:
        """Call ``fn()`` once the request in flight has landed (applied, failed or refused); now
        if none is in flight.  Each ``fn`` is called once however often it was passed meanwhile.

        For what follows the parameters but is not the sweep's result: the page's URL and the
        mesh-harmonic sliders that move with the load.  Sent while the sweep runs, their messages
        (and the page's answer to a new URL) cost the server's event loop ~30-40 ms of Python that
        the sweep's threads wait for (the GIL), and the page CPU that the two cores share.  On a
        server they run on the session's event loop behind the spectra's redraw, handed to
        :attr:`deliver` (the dashboard's: once the page has painted the new spectra), as the
        jump location of a new run does."""
        with self.requests.lock:
            if self.busy:
                self._followers[fn] = None
                return
        fn()

    def _take_followers(self) -> list:
        followers, self._followers = list(self._followers), {}
        return followers

    def _call_followers(self, followers: list, now: bool = False) -> None:
        """Call them: ``now`` (a request that ran inline, or outside a server session), else
        on the session's event loop through :attr:`deliver`."""
        doc = self.requests.doc
        if now or doc is None or doc.session_context is None:
            for fn in followers:
                fn()
        elif followers:
            doc.add_next_tick_callback(functools.partial(self._deliver, doc, followers))

    def _deliver(self, doc, followers: list) -> None:
        with set_curdoc(doc):
            for fn in followers:
                if self.deliver is None:
                    fn()
                else:
                    self.deliver(fn)

    def close(self) -> None:
        """Drop this session's state (its session was destroyed): runs still in flight are
        discarded when they finish and the held result is released (the cache keeps its own)."""
        self.requests.close()
        with self.requests.lock, param.discard_events(self):  # the views' documents are gone
            self._requested_key = None
            self._followers = {}
            self.param.update(run=None, jumps=None, busy=False, locating=False)

    @property
    def result(self) -> hypoid.SweepResult | None:
        return None if self.run is None else self.run.result
