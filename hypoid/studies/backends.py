"""Where independent cells run: this machine's cores, or a dask.distributed cluster.

A *backend* is a context manager with one method, ``imap_unordered(fn, items)``, yielding
``(index, fn(items[index]))`` as results arrive (not in input order), so a caller can save each
result the moment it exists.  Two are provided:

* :class:`LocalBackend` -- a thread pool.  The numba kernels release the GIL, so threads use all
  cores without copying anything into other processes (the same choice as
  :func:`hypoid.analysis.boundary_map.run_local`).
* :class:`DaskBackend` -- a :class:`distributed.Client`, either to an existing scheduler
  (``scheduler="tcp://host:8786"``) or to a :class:`distributed.LocalCluster` of worker processes
  started for the run and closed after it.  A task lost with its worker is rescheduled by the
  scheduler; a task that the scheduler gives up on (:class:`distributed.KilledWorker`, after
  ``distributed.scheduler.allowed-failures`` worker deaths) is resubmitted here up to
  ``resubmits`` times; an exception raised by the task itself is retried ``retries`` times.

:func:`make_runner` adapts either to the runner signature of :mod:`hypoid.analysis.boundary_map`
(``runner(cases, task, progress=None, max_workers=None) -> list``) so ``boundary_map`` and
``regime_map`` run on dask unchanged.
"""
from __future__ import annotations

import os
import uuid
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Any, Callable, Iterator, Sequence

from hypoid.model.errors import ValidationError

BACKENDS = ("local", "dask")
#: Seconds to wait for a scheduler to answer / for workers of a fresh LocalCluster.
CONNECT_TIMEOUT = 60


class LocalBackend:
    """Threads on this machine (``workers`` threads; default: all cores)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        if workers is not None and int(workers) < 1:
            raise ValidationError("workers", f"must be >= 1, got {workers}")
        self.workers = int(workers) if workers else (os.cpu_count() or 1)
        self._pool: ThreadPoolExecutor | None = None

    def __enter__(self) -> "LocalBackend":
        self._pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="hypoid-cell")
        return self

    def __exit__(self, *exc) -> None:
        # On an interrupt, queued items are dropped; running ones finish (threads cannot be
        # killed) but their results are not collected.
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence) -> Iterator[tuple[int, Any]]:
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


class DaskBackend:
    """A dask.distributed client: to ``scheduler``, to a given ``client``, or to a fresh
    :class:`~distributed.LocalCluster` of ``workers`` single-threaded worker processes."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, *, client=None,
                 retries: int = 2, resubmits: int = 2):
        if workers is not None and int(workers) < 1:
            raise ValidationError("workers", f"must be >= 1, got {workers}")
        if scheduler is not None and client is not None:
            raise ValidationError("scheduler", "give a scheduler address or a client, not both")
        if scheduler is not None and not isinstance(scheduler, str):
            raise ValidationError("scheduler", f"expected an address such as tcp://host:8786, got {scheduler!r}")
        self.scheduler = scheduler
        self.workers = int(workers) if workers else None
        self.retries = int(retries)
        self.resubmits = int(resubmits)
        self.client = client
        self._own_client = client is None
        self._cluster = None
        #: Tasks resubmitted after the scheduler declared them KilledWorker (for reports/tests).
        self.resubmitted = 0

    def __enter__(self) -> "DaskBackend":
        from distributed import Client, LocalCluster

        if self.client is not None:
            return self
        if self.scheduler is not None:
            self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
        else:
            # Processes, one thread each: the cells are CPU-bound numba code, and a process per
            # worker is what a real cluster has (so worker loss is exercised for real).
            # dashboard_address=":0": the scheduler's HTTP server always starts (None still means
            # port 8787), so take a free port rather than warn when another cluster holds 8787.
            n = self.workers or os.cpu_count() or 1
            self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                         dashboard_address=":0")
            self.client = Client(self._cluster)
        return self

    def __exit__(self, *exc) -> None:
        if self._own_client and self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence) -> Iterator[tuple[int, Any]]:
        from distributed import KilledWorker
        from distributed import as_completed as dask_as_completed

        client = self.client
        run = uuid.uuid4().hex[:8]
        # pure=False: the same item in a later (resumed) run is computed afresh, never served
        # from a stale result the scheduler may still hold under a content-derived key.
        index, attempts, live = {}, {}, {}

        def submit(i: int, attempt: int):
            fut = client.submit(fn, items[i], key=f"hypoid-cell-{run}-{i}-{attempt}", retries=self.retries,
                                pure=False)
            index[fut.key], attempts[i], live[fut.key] = i, attempt, fut
            return fut

        # loop=client.loop: as_completed would otherwise bind to the *default* client's loop.
        ac = dask_as_completed([submit(i, 0) for i in range(len(items))], loop=client.loop)
        try:
            for fut in ac:
                i = index[fut.key]
                live.pop(fut.key, None)
                if fut.status == "error":
                    err = fut.exception()
                    if isinstance(err, KilledWorker) and attempts[i] < self.resubmits:
                        self.resubmitted += 1
                        ac.add(submit(i, attempts[i] + 1))
                        continue
                    raise err
                result = fut.result()
                del fut  # the last reference: the cluster frees its copy, the caller keeps it
                yield i, result
        finally:
            # Interrupted or failed: stop the rest of this run's tasks on the cluster.
            if live and client.status == "running":
                client.cancel(list(live.values()))
            live.clear()


def make_backend(backend: str = "local", scheduler: str | None = None, workers: int | None = None, *,
                 client=None):
    """A backend by name: ``"local"`` (threads) or ``"dask"`` (scheduler, client or LocalCluster)."""
    if backend == "local":
        if scheduler is not None:
            raise ValidationError("scheduler", "only used with backend 'dask'")
        return LocalBackend(workers)
    if backend == "dask":
        return DaskBackend(scheduler, workers, client=client)
    raise ValidationError("backend", f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")


def make_runner(backend: str = "local", scheduler: str | None = None, workers: int | None = None, *, client=None):
    """A runner for :func:`hypoid.analysis.boundary_map.boundary_map` / ``regime_map`` on the given backend.

    Same signature as :func:`hypoid.analysis.boundary_map.run_local`; results come back in input order.
    ``max_workers`` (passed by the maps) is honoured when ``workers`` was not given.
    """
    make_backend(backend, scheduler, workers, client=client)  # validate now, not at first use

    def runner(cases, task, progress=None, max_workers=None) -> list:
        cases = list(cases)
        out: list = [None] * len(cases)
        with make_backend(backend, scheduler, workers or max_workers, client=client) as be:
            for i, res in be.imap_unordered(task, cases):
                out[i] = res
                if progress is not None:
                    progress(1)
        return out

    runner.backend = backend
    return runner


__all__ = ["BACKENDS", "DaskBackend", "LocalBackend", "make_backend", "make_runner"]
