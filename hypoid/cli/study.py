"""``hypoid study --config FILE``: a grid or Monte Carlo study, locally or on dask, resumable.

Also home of the backend options (``--backend``, ``--scheduler``, ``--workers``) shared with
``hypoid map``: :func:`add_backend_options` adds them, :func:`runner_from_args` turns them into a
runner for :func:`hypoid.analysis.boundary_map.boundary_map`.
"""
from __future__ import annotations

import shutil
import signal
import sys
from contextlib import contextmanager
from pathlib import Path

from tqdm.auto import tqdm

from hypoid.cli.options import (UsageError, add_output_option, add_progress_options, add_table_option, show_progress,
                                subcommand, table_from_args)


def add_backend_options(p, workers_help: str = "threads (local) or worker processes (dask LocalCluster); "
                                               "default: all cores") -> None:
    g = p.add_argument_group("backend")
    g.add_argument("--backend", choices=["local", "dask"], default="local",
                   help="local: this machine's cores (threads); dask: a dask.distributed cluster")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="with --backend dask: an existing scheduler (default: start a LocalCluster for the run)")
    g.add_argument("--workers", type=int, metavar="N", help=workers_help)


def _check_backend_args(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    if args.scheduler is not None:
        if args.backend != "dask":
            raise UsageError("--scheduler: only with --backend dask")
        if args.workers is not None:
            raise UsageError("--workers: an existing cluster (--scheduler) has its own workers")


def runner_from_args(args):
    """The map runner the backend options ask for (the local thread runner by default)."""
    from hypoid.studies.backends import make_runner

    _check_backend_args(args)
    return make_runner(args.backend, args.scheduler, args.workers)


@contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (a batch system's kill) unwinds like Ctrl-C, so the cluster is closed and the
    message says how to resume; cells already saved are safe either way."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. called from a test runner thread)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def cmd_study(args) -> int:
    from hypoid.studies.study import run_study, write_dataset
    from hypoid.studies.config import load_config, study_from_config
    from hypoid.studies.store import CellStore

    _check_backend_args(args)
    out = Path(args.output)
    if out.suffix.lower() not in (".nc", ".zarr"):
        raise UsageError(f"--output: expected a .nc file or a .zarr store, got {args.output!r}")
    if not out.resolve().parent.is_dir():
        raise UsageError(f"--output: directory {str(out.resolve().parent)!r} does not exist")
    study = study_from_config(load_config(args.config), base_dir=Path(args.config).parent,
                              table=table_from_args(args))
    store = Path(args.store) if args.store else out.with_name(out.name + ".cells")
    if store.exists() and not args.resume and any(store.iterdir()):
        raise UsageError(f"--store: {str(store)!r} already exists; continue it with --resume or remove it")
    done = len(CellStore.open(store, study, resume=True).done()) if args.resume and store.exists() else 0
    print(f"study: {study.kind}, {study.n_cells} cells ({' x '.join(map(str, study.shape))} over "
          f"{', '.join(study.dims)}), task {study.task}, {study.frequencies.size} frequencies; "
          f"backend {args.backend}; store {store}"
          + (f"; resuming: {done} done, {study.n_cells - done} to compute" if args.resume else ""), file=sys.stderr)
    show = show_progress(args)
    try:
        with _sigterm_as_interrupt(), tqdm(total=study.n_cells, initial=done, desc="study", unit="cell",
                                           file=sys.stderr, disable=not show, leave=False) as bar:
            run = run_study(study, store, backend=args.backend, scheduler=args.scheduler, workers=args.workers,
                            resume=args.resume, progress=bar.update)
    except KeyboardInterrupt:
        saved = len(CellStore(store, study.n_cells).done()) if store.is_dir() else 0
        print(f"interrupted: {saved} of {study.n_cells} cells saved in {store}; "
              f"rerun with --resume to compute the rest", file=sys.stderr)
        raise
    write_dataset(run.dataset, out)
    if not args.keep_store:
        shutil.rmtree(store)
    print(f"study: computed {len(run.computed)} cells, reused {run.reused} -> {out}", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = subcommand(sub, "study", cmd_study,
                   "grid or Monte Carlo study from a config file (local or dask; resumable)")
    p.add_argument("--config", required=True, metavar="FILE", help="study config (.toml or .json)")
    add_output_option(p, "FILE.nc|DIR.zarr", "consolidated result")
    p.add_argument("--store", metavar="DIR", help="per-cell store (default: OUTPUT.cells next to the output)")
    p.add_argument("--resume", action="store_true", help="keep the cells already in the store, compute the rest")
    p.add_argument("--keep-store", action="store_true", help="keep the per-cell store after consolidating")
    add_table_option(p)  # replaces the config's table (its content is part of the study: --resume checks it)
    add_backend_options(p)
    add_progress_options(p)
