"""Periodic-orbit branches for the spectra overlay, on request: cached, off the event loop.

:class:`BranchRunner` follows the sweep runner.  While ``enabled`` (the "Periodic orbits"
toggle) every new sweep run starts :func:`hypoid.analysis.continuation.compute_branches` for the same
load case and frequency range (shooting + pseudo-arclength continuation, 0.5-1 s over
0.8..1.1 and 1-4 s over the paper's 0.1..2.5 on this machine), in Panel's thread pool when
served, memoised on the parameters.  As with the sweeps, every request takes a ticket and only
the newest is applied; an outdated computation is abandoned at its next seed.  Disabled, nothing
is computed and the overlay is empty.

The orbits are fixed points of the RK4 period map of the sweeps (same steps per period), so
with the rk4 integrator a stable orbit *is* the sweep's steady state; with dopri5 selected the
branches are still those of the RK4 map (the status says so).
"""
from __future__ import annotations

import time

import panel as pn
import param

import hypoid
from hypoid.analysis.continuation import BranchSet, compute_branches

from .compute import CACHE_ITEMS, Run, SweepRunner
from .latest import Abandoned, LatestWins, page_outcome
from .parameters import KEY_HASH_FUNCS, case_from_key

#: At most this many seed frequencies per direction (the seed grid is the sweep's own grid,
#: coarsened only for very fine grids: seeds already on a branch cost a coverage check each).
MAX_SEEDS = 500
#: Branches of period 1..MAX_PERIOD mesh cycles are followed.
MAX_PERIOD = 2


class _SeedProgress:
    """Progress sink of :func:`compute_branches` (excluded from the cache key): updates the
    runner's status at most every ``INTERVAL`` s and abandons an outdated computation."""

    INTERVAL = 0.25

    def __init__(self, runner: "BranchRunner", ticket: int):
        self.runner, self.ticket = runner, ticket
        self._last = time.perf_counter()

    def __call__(self, i: int, n: int) -> None:
        if not self.runner.requests.current(self.ticket):
            raise Abandoned
        now = time.perf_counter()
        if now - self._last >= self.INTERVAL:
            self._last = now
            self.runner.status = f"Computing branches… (seed {i + 1} of {n})"


def branch_key(sweep_key: tuple) -> tuple:
    """The branch computation's identity from a sweep key: the case, the frequency grid and the
    mesh table (the integrator is not part of it; shooting uses the RK4 map)."""
    return (*sweep_key[:6], *sweep_key[7:])


def seed_step(w_min: float, w_max: float, w_step: float) -> float:
    return max(float(w_step), (float(w_max) - float(w_min)) / MAX_SEEDS)


def _branches(key: tuple, progress: _SeedProgress | None = None) -> BranchSet:
    w_min, w_max, w_step = key[3:6]
    case = case_from_key((*key[:6], "rk4", *key[6:]))
    if not w_max > w_min:
        raise hypoid.ValidationError("w_max", f"must exceed w_min = {w_min:g}, got {w_max:g}")
    return compute_branches(case, w_min, w_max, seed_step=seed_step(w_min, w_max, w_step),
                            max_period=MAX_PERIOD, progress=progress)


#: The branches, memoised on the key (shared by all sessions of the server).
cached_branches = pn.cache(_branches, max_items=CACHE_ITEMS, policy="LRU",
                           hash_funcs={_SeedProgress: lambda _: b"progress", **KEY_HASH_FUNCS})


def summary(bs: BranchSet, seconds: float, method: str) -> str:
    df = bs.to_dataframe()
    kinds = bs.bifurcation_frame()["type"].value_counts().to_dict()
    names = {"fold": "fold", "period_doubling": "period doubling", "torus": "torus"}
    bif = ", ".join(f"{n} {names[k]}{'s' if n > 1 else ''}" for k, n in kinds.items()) or "no bifurcations"
    unstable = int((~df["stable"]).sum()) if len(df) else 0
    text = (f"{len(bs.branches)} branch{'es' if len(bs.branches) != 1 else ''}, {len(df)} orbits "
            f"({unstable} unstable), {bif} · {seconds:.1f} s")
    if method != "rk4":
        text += " · orbits of the RK4 period map (the sweep uses " + method + ")"
    hidden = bs.unreached()
    if hidden:
        text += (" · ⚠ stable response" + ("s" if len(hidden) > 1 else "") + " neither sweep reaches: ω/ωn "
                 + "; ".join(r.describe() for r in hidden))
    return text


class BranchRunner(param.Parameterized):
    """The periodic-orbit branches of the current sweep's case, when ``enabled``."""

    runner = param.ClassSelector(class_=SweepRunner)
    enabled = param.Boolean(default=False, label="Periodic orbits: stable/unstable branches",
                            doc="Compute the branches of the current case and overlay them on the spectra")
    branches = param.ClassSelector(class_=BranchSet, allow_None=True, doc="Latest applied branches")
    key = param.Parameter(default=None, doc="branch_key of ``branches``")
    busy = param.Boolean(default=False, doc="A branch computation is in flight")
    status = param.String(default="", doc="What the overlay shows, or what is being computed")
    error = param.String(default="", doc="Message of the latest failed computation ('' if none)")
    seconds = param.Number(default=0.0, doc="Compute time of ``branches`` (s, 0 when cached)")

    def __init__(self, **params):
        super().__init__(**params)
        # the sweep runner knows the session (a branch request may start from a pool thread)
        self.requests = LatestWins(session_of=self.runner.requests)
        self._requested = None
        # after the views' watchers of the same run (lower precedences run first): started
        # inline (a notebook), the computation then never delays the new spectra
        self.runner.param.watch(self._on_run, ["run"], precedence=10)
        self.param.watch(self._on_enabled, ["enabled"])

    def _on_enabled(self, event) -> None:
        if event.new:
            self.request(self.runner.run)
        else:
            self.clear()

    def _on_run(self, event) -> None:
        if self.enabled:
            self.request(event.new)

    def clear(self) -> None:
        """Drop the overlay and abandon any computation in flight."""
        self.requests.issue()
        with self.requests.lock:
            self._requested = None
            self.param.update(branches=None, key=None, busy=False, status="", error="")

    def request(self, run: Run | None, threaded: bool | None = None) -> None:
        """Start the branch computation for ``run``'s case and range (repeated keys ignored)."""
        if run is None:
            return
        key = branch_key(run.key)
        if key == self._requested:
            if self.branches is not None and self.key == key:  # e.g. only the integrator changed
                self.status = summary(self.branches, self.seconds, run.key[6])
            return
        self._requested = key
        ticket = self.requests.issue()
        with self.requests.lock:
            # the old overlay belongs to another case: never show it with the new sweep
            self.param.update(branches=None, key=None, busy=True, error="", status="Computing branches…")
        method = run.key[6]
        self.requests.start(lambda: self._execute(key, ticket, method), threaded)

    def _execute(self, key: tuple, ticket: int, method: str) -> None:
        t0 = time.perf_counter()
        try:
            bs, error = page_outcome(lambda: cached_branches(key, _SeedProgress(self, ticket)), "branches",
                                     "branch computation")
        except Abandoned:
            return
        seconds = time.perf_counter() - t0
        with self.requests.applying(ticket) as current:
            if not current:
                return  # a newer request (or the toggle switched off, or the session ended) wins
            if bs is None:
                self._requested = None  # allow retrying the same input
                self.param.update(busy=False, error=error, status=error)
                return
            self.param.update(branches=bs, key=key, busy=False, seconds=seconds, error="",
                              status=summary(bs, seconds, method))
