"""Benchmark of the beyond-periodic tools (#18), all measured in this process:

- what the stroboscopic samples (K = 32) add to a 482-point sweep (ratio to ``samples=0``);
- what the Lyapunov exponents add to it (seconds and ratio to ``lyapunov_periods=0``) and the
  whole sweep with them, wall and CPU seconds (the issue's goal: <= 2 s);
- a basin of attraction at Tp 0.99, w = 1.84: the attractor search (continuation) and the grid
  (``--grid`` per axis, local threads), with the periods integrated per second; and, on a
  ``--compare`` grid, the checked early capture against waiting for the plain tolerance
  (``early_capture=False``, the previous rule) in the same run, with the cells whose labels differ.

Best of ``--repeat`` warm runs; the machine is shared, so the ratios are what to read.
Run: ``python benchmarks/bench_chaos.py [--repeat 3] [--grid 200]``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import hypoid
from hypoid.analysis.basins import basins, find_attractors


def best(fn, repeat: int) -> float:
    return best_wall_cpu(fn, repeat)[0]


def best_wall_cpu(fn, repeat: int) -> tuple[float, float]:
    """Best wall and best CPU seconds (all threads of the process) of ``repeat`` warm runs; the
    CPU time is what to read on a loaded machine, where the wall time waits for the cores."""
    fn()  # warm: load or compile the kernels
    wall = cpu = np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--grid", type=int, default=200)
    ap.add_argument("--compare", type=int, default=50, help="grid of the early/plain capture comparison")
    ap.add_argument("--skip-sweeps", action="store_true")
    args = ap.parse_args()
    for tp in () if args.skip_sweeps else (2.01, 0.99):
        case = hypoid.LoadCase.from_table(tp)
        plain = best(lambda: hypoid.sweep(case, samples=0, lyapunov_periods=0), args.repeat)
        samples, samples_cpu = best_wall_cpu(lambda: hypoid.sweep(case, samples=32, lyapunov_periods=0), args.repeat)
        full, full_cpu = best_wall_cpu(lambda: hypoid.sweep(case), args.repeat)
        print(f"Tp {tp}: 482-point sweep {plain:.3f} s without samples or exponents; "
              f"samples (K = 32) x{samples / plain:.3f}; "
              f"exponents add {full - samples:+.3f} s (x{full / samples:.3f}); with them the sweep takes "
              f"{full:.3f} s wall, {full_cpu:.3f} s CPU ({full_cpu - samples_cpu:+.3f} s CPU for the exponents)")
    case = hypoid.LoadCase.from_table(0.99)
    t0 = time.perf_counter()
    atts = find_attractors(case, 1.84)
    t_att = time.perf_counter() - t0
    basins(case, 1.84, grid=8, attractors=atts)  # warm
    t0 = time.perf_counter()
    ds = basins(case, 1.84, grid=args.grid, attractors=atts)
    t_grid = time.perf_counter() - t0
    periods = int(ds["periods"].sum())
    fractions = ", ".join(f"{int(ds.n_periods[k])}-periodic {ds.impact.values[k]} {float(ds.fraction[k]):.3f}"
                          for k in range(ds.sizes["attractor"]))
    print(f"basins Tp 0.99 w 1.84: attractor search {t_att:.2f} s ({len(atts)} attractors); "
          f"{args.grid} x {args.grid} grid {t_grid:.2f} s ({periods} periods, {periods / t_grid:.0f} periods/s); "
          f"{fractions}, other {ds.attrs['fraction_other']:.3f}; mean {periods / ds['basin'].size:.1f} "
          f"periods per start")
    g = args.compare
    t0 = time.perf_counter()
    early = basins(case, 1.84, grid=g, attractors=atts)
    t_early = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain = basins(case, 1.84, grid=g, attractors=atts, early_capture=False)
    t_plain = time.perf_counter() - t0
    differ = int((early["basin"].values != plain["basin"].values).sum())
    print(f"{g} x {g} grid: early capture {t_early:.2f} s ({float(early['periods'].mean()):.1f} periods per "
          f"start), plain tolerance {t_plain:.2f} s ({float(plain['periods'].mean()):.1f}): x{t_plain / t_early:.1f}; "
          f"{differ} of {g * g} labels differ")


if __name__ == "__main__":
    main()
