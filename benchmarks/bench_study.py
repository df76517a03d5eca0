"""Parallel efficiency of a study on dask with 1 and 2 worker processes, and dask's per-task cost.

The same grid study (``--cells`` cells over Tp, zeta; each cell a jump-detecting up/down sweep
over w = 0.5..1.5 step 0.01 by default) runs on a fresh :class:`distributed.LocalCluster` of 1 and of 2
single-threaded worker processes, and on the local thread backend with 1 and 2 threads.
Printed per configuration: wall time (cluster start-up excluded, workers warmed so numba's
cache is loaded), efficiency ``E_n = T_1 / (n T_n)`` against the 1-worker run of the same
backend, and the CPU seconds the workers got with ``busy = cpu / (n T_n)`` -- on a shared
machine a busy fraction below 1 shows the workers waiting for a core, not dask overhead.  Then the overhead of one dask task (a no-op round trip through scheduler and worker,
averaged over ``--noop`` tasks on the 2-worker cluster) next to the mean cost of one cell.

All results are checked bitwise equal to the 1-thread local run.  The machine is shared: the
load average is printed with the results, and ``--repeat`` keeps the best of several runs.

Run: ``python benchmarks/bench_study.py [--cells 8] [--repeat 2] [--noop 400] [--w-min 0.5 --w-max 1.5]``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import hypoid
from hypoid.studies.backends import DaskBackend, LocalBackend
from hypoid.studies.study import Study, run_study


def _warm() -> int:
    """Load the numba cache in a worker (one tiny sweep), so the timing measures cells only."""
    import hypoid as h

    h.sweep(h.LoadCase.from_table(2.01), [1.0, 1.01], parallel=False)
    return os.getpid()


def _noop(x):
    return x


def make_study(cells: int, w_min: float, w_max: float) -> Study:
    zetas = [0.04, 0.06, 0.08, 0.1][: max(1, min(4, cells // 2))]
    n_tp = -(-cells // len(zetas))
    tps = np.round(np.linspace(1.37, 2.81, n_tp), 12)
    return Study.grid({"tp": tps, "zeta": zetas}, frequencies=hypoid.frequency_grid(w_min, w_max, 0.01))


def _cpu() -> float:
    return time.process_time()


def timed(study: Study, backend, repeat: int, client=None) -> tuple[float, float, object]:
    """Best wall time over ``repeat`` runs, the CPU seconds the workers used in that run, the dataset."""
    best, best_cpu, ds = np.inf, np.nan, None
    for _ in range(repeat):
        d = Path(tempfile.mkdtemp(prefix="bench-study-"))
        try:
            c0 = sum(client.run(_cpu).values()) if client is not None else time.process_time()
            t0 = time.perf_counter()
            ds = run_study(study, d / "store", backend=backend).dataset
            wall = time.perf_counter() - t0
            cpu = (sum(client.run(_cpu).values()) if client is not None else time.process_time()) - c0
            if wall < best:
                best, best_cpu = wall, cpu
        finally:
            shutil.rmtree(d)
    return best, best_cpu, ds


def same(a, b) -> bool:
    return all(a[k].values.tobytes() == b[k].values.tobytes() for k in a.data_vars)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--noop", type=int, default=400)
    ap.add_argument("--w-min", type=float, default=0.5)
    ap.add_argument("--w-max", type=float, default=1.5)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    study = make_study(args.cells, args.w_min, args.w_max)
    print(f"study: {study.n_cells} cells ({' x '.join(map(str, study.shape))} over {', '.join(study.dims)}), "
          f"{study.frequencies.size} frequencies each; cpu_count {os.cpu_count()}; "
          f"load average before {os.getloadavg()[0]:.2f}")
    _warm()
    rows, ref = [], None
    for n in (1, 2):
        t, cpu, ds = timed(study, LocalBackend(n), args.repeat)
        ref = ds if ref is None else ref
        rows.append(("local threads", n, t, cpu, same(ds, ref)))
        print(f"  local {n} thread(s): {t:.2f} s, load average {os.getloadavg()[0]:.2f}", flush=True)
    overhead = None
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
                Client(cluster) as client:
            client.run(_warm)
            t, cpu, ds = timed(study, DaskBackend(client=client), args.repeat, client)
            rows.append(("dask processes", n, t, cpu, same(ds, ref)))
            print(f"  dask {n} worker(s): {t:.2f} s, load average {os.getloadavg()[0]:.2f}", flush=True)
            if n == 2:
                client.gather(client.map(_noop, range(50), pure=False))  # warm the comms
                t0 = time.perf_counter()
                client.gather(client.map(_noop, range(args.noop), pure=False))
                overhead = (time.perf_counter() - t0) / args.noop
    # busy = CPU seconds the workers got / (n x wall): below 1 means they waited for a core
    # (other processes on the shared machine), which caps the efficiency whatever dask does.
    print(f"{'backend':<16}{'workers':>8}{'wall s':>9}{'efficiency':>12}{'cpu s':>8}{'busy':>7}  bitwise = local")
    base = {}
    for name, n, t, cpu, ok in rows:
        base.setdefault(name, t)
        print(f"{name:<16}{n:>8}{t:>9.2f}{base[name] / (n * t):>12.2f}{cpu:>8.2f}{cpu / (n * t):>7.2f}  {ok}")
    cell = base["dask processes"] / study.n_cells
    print(f"dask per-task overhead (no-op round trip, 2 workers, {args.noop} tasks): {overhead * 1e3:.1f} ms "
          f"= {overhead / cell:.2%} of one cell ({cell:.2f} s)")
    print(f"load average after {os.getloadavg()[0]:.2f} (2 cores shared with other work: efficiency below 1 "
          "includes that contention)")


if __name__ == "__main__":
    main()
