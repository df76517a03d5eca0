"""Benchmark of the work unit: Tp 2.01, w = 0.10..2.50 step 0.01, up and down (482 points).

Prints, all measured in this process (ratios are what matter on a shared, noisy machine):
- the warm wall time of the work unit with hypoid (best of ``--repeat`` runs), both branches in
  parallel and one branch after the other;
- a scipy ``solve_ivp`` (RK45, rtol 1e-6, max step T/64, 200 periods per point: brute force as
  a user of scipy would write it) on a subset of the same points, extrapolated to all 482;
- the ratio of the two, and the RK4 kernel's raw speed in steps per second on one core
  (an impacting point, where steps are located-switch steps too, and a contact point);
- the time to the first sweep in a fresh process with a warm numba cache.

Run: ``python benchmarks/bench_sweep.py [--repeat 7] [--scipy-points 4]``.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import hypoid
from hypoid.numerics.equation import coefficients, mesh_force, regime_of
from hypoid.numerics.period_stats import NPS
from hypoid.numerics.period_table import steps_per_period, tabulate
from hypoid.numerics.rk4 import NO_JACOBIAN, rk4_period
from hypoid.numerics.tableau import RK4_A, RK4_B, RK4_C

TP = 2.01


def time_work_unit(case, repeat: int, parallel: bool) -> float:
    hypoid.sweep(case, parallel=parallel)  # warm (loads or compiles the kernels)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        hypoid.sweep(case, parallel=parallel)
        best = min(best, time.perf_counter() - t0)
    return best


def scipy_point(case, w: float, periods: int = 200) -> float:
    """Brute force with solve_ivp: integrate ``periods`` mesh periods, return elapsed seconds."""
    prm = case.to_array()

    def rhs(t, y):
        c, F, k, dk, L, dL = coefficients(t, w, prm)
        r = regime_of(y[0])
        return [y[1], F - L * mesh_force(y[0], y[1], r, k, prm)]

    T = 2 * np.pi / w
    t0 = time.perf_counter()
    solve_ivp(rhs, (0.0, periods * T), [1 + case.fs, 0.0], method="RK45", rtol=1e-6, max_step=T / 64)
    return time.perf_counter() - t0


def kernel_steps_per_second(case, w: float, periods: int = 2000) -> float:
    prm = case.to_array()
    n = steps_per_period(w, 256)
    h = 2 * np.pi / w / n
    table = tabulate(w, prm, n)
    maps = np.zeros((3, n, 6))
    built = np.zeros(3, dtype=np.int64)
    ps = np.zeros(NPS)
    x = np.array([1 + case.fs, 0.0])
    empty = np.zeros((0, 3))
    args = (prm, w, h, table, maps, built, case.fs, RK4_A, RK4_B, RK4_C, ps, empty, 0,
            NO_JACOBIAN)
    for _ in range(50):
        rk4_period(x, *args)
    t0 = time.perf_counter()
    for _ in range(periods):
        rk4_period(x, *args)
    return periods * n / (time.perf_counter() - t0)


def cold_process_first_sweep() -> float:
    code = ("import time; t=time.perf_counter(); import hypoid; "
            "hypoid.sweep(hypoid.LoadCase.from_table(2.01)); print(time.perf_counter()-t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--scipy-points", type=int, default=4)
    args = ap.parse_args(argv)
    case = hypoid.LoadCase.from_table(TP)
    n_points = 2 * hypoid.frequency_grid().size

    par = time_work_unit(case, args.repeat, parallel=True)
    ser = time_work_unit(case, args.repeat, parallel=False)
    ws = np.linspace(0.1, 2.5, args.scipy_points + 2)[1:-1]
    per_point = np.mean([scipy_point(case, w) for w in ws])
    scipy_total = per_point * n_points
    impact_sps = kernel_steps_per_second(case, 1.0)  # S1: two located switches per period
    contact_sps = kernel_steps_per_second(case, 1.5)  # N1: affine steps only
    first = cold_process_first_sweep()

    print(f"work unit: Tp {TP}, {n_points} points (w 0.10..2.50 step 0.01, up and down)")
    print(f"  hypoid rk4, branches in parallel : {par * 1e3:8.1f} ms (best of {args.repeat})")
    print(f"  hypoid rk4, branches in sequence : {ser * 1e3:8.1f} ms")
    print(f"  scipy solve_ivp RK45, 200 periods: {scipy_total:8.1f} s  "
          f"({per_point:.2f} s/point x {n_points}, from {len(ws)} points)")
    print(f"  speed-up over scipy              : {scipy_total / par:8.0f} x")
    print(f"kernel (one core): {contact_sps / 1e6:.0f} M RK4 steps/s in contact (w 1.5), "
          f"{impact_sps / 1e6:.0f} M steps/s with impacts (w 1.0)")
    print(f"fresh process, warm cache: import + first sweep {first:.2f} s")


if __name__ == "__main__":
    main()
