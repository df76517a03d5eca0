"""Tp*(zeta) by the exact cusp continuation against bisection over sweeps, in the same run.

Exact: :func:`hypoid.analysis.exact_boundary.critical_loads` over ``--zetas`` (default 0.01..0.1, 19
values): the cusp of the fold curves located once and continued in zeta, plus the grazing load
Tp_g per zeta (the default of ``critical_loads`` and of ``hypoid boundary``), timed on one thread
(``workers=1``) and on ``--workers`` threads (default: all cores; the chains above and below the
seed zeta side by side), the two checked equal number for number; then once more on the threads
with the back-side grazing load Tp_b as well (``back_grazing=True``).  Bisection: :func:`hypoid.analysis.boundary_map.refine_critical_load` -- up/down sweeps with
jump detection, bisecting Tp in the table's range [0.99, 3.27] to a bracket of ``--tol`` (1e-3)
-- at every ``--bisect-every``-th zeta (all by default with ``--bisect-every 1``); its time per
zeta is projected to the whole series for the ratio.

Printed: wall and CPU seconds of both, the ratios (wall and CPU, same run), and Tp* of both side
by side.  The
machine is shared: the load average is printed with the results; ``busy = cpu / wall`` below 1
shows the process waiting for a core.

Run: ``python benchmarks/bench_boundary.py [--bisect-every 3] [--tol 1e-3]``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import hypoid
from hypoid.analysis import exact_boundary as xb
from hypoid.analysis.boundary_map import refine_critical_load


def _clock():
    return time.perf_counter(), time.process_time()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zetas", default="0.01:0.1:19", help="LO:HI:N (default 0.01:0.1:19)")
    ap.add_argument("--bisect-every", type=int, default=3, help="bisect every k-th zeta (default 3)")
    ap.add_argument("--tol", type=float, default=1e-3, help="bisection bracket width (default 1e-3)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="threads (default: all cores)")
    args = ap.parse_args(argv)
    lo, hi, n = args.zetas.split(":")
    zetas = np.round(np.linspace(float(lo), float(hi), int(n)), 12)

    # warm the numba cache (compiled code is loaded once per process)
    xb.critical_loads([0.04], w_min=0.9, w_max=1.05, grazing=False)
    hypoid.sweep(hypoid.LoadCase.from_table(2.01), [1.0, 1.01], parallel=False)

    w0, c0 = _clock()
    serial = xb.critical_loads(zetas, workers=1)
    w1, c1 = _clock()
    t_serial, cpu_serial = w1 - w0, c1 - c0
    w0, c0 = _clock()
    threaded = xb.critical_loads(zetas, workers=args.workers)
    w1, c1 = _clock()
    t_star, cpu_star = w1 - w0, c1 - c0
    bitwise = [a.to_dict() for a in serial] == [b.to_dict() for b in threaded]
    w0, c0 = _clock()
    exact = xb.critical_loads(zetas, back_grazing=True, workers=args.workers)
    w1, c1 = _clock()
    t_exact, cpu_exact = w1 - w0, c1 - c0
    same = all(a.tp_star == b.tp_star or not (np.isfinite(a.tp_star) or np.isfinite(b.tp_star))
               for a, b in zip(threaded, exact))

    rows = []
    t_bis, cpu_bis, n_bis = 0.0, 0.0, 0
    for k, r in enumerate(exact):
        if k % args.bisect_every:
            rows.append((r, None, None))
            continue
        w0, c0 = _clock()
        try:
            b = refine_critical_load(float(r.zeta), 0.99, 3.27, tol_tp=args.tol)
        except Exception as err:  # noqa: BLE001  (report and go on)
            b = (np.nan, np.nan)
            print(f"zeta {r.zeta}: bisection failed: {err}")
        w1, c1 = _clock()
        t_bis += w1 - w0
        cpu_bis += c1 - c0
        n_bis += 1
        rows.append((r, b, w1 - w0))

    per_zeta_bis = t_bis / max(n_bis, 1)
    projected = per_zeta_bis * zetas.size
    projected_cpu = cpu_bis / max(n_bis, 1) * zetas.size
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"Tp*, Tp_g, 1 thread : {zetas.size} zetas in {t_serial:.2f} s wall, {cpu_serial:.2f} s CPU "
          f"(busy {cpu_serial / t_serial:.2f})")
    print(f"Tp*, Tp_g, {args.workers} threads: {zetas.size} zetas in {t_star:.2f} s wall, {cpu_star:.2f} s CPU "
          f"(busy {cpu_star / t_star:.2f}); {t_serial / t_star:.2f}x the 1-thread wall; "
          f"the same numbers bit for bit: {bitwise}")
    print(f"+ Tp_b, {args.workers} threads   : {zetas.size} zetas in {t_exact:.2f} s wall, {cpu_exact:.2f} s CPU "
          f"(busy {cpu_exact / t_exact:.2f}); {t_exact / zetas.size:.3f} s per zeta; the same Tp*: {same}")
    print(f"bisect  : {n_bis} zetas in {t_bis:.2f} s wall, {cpu_bis:.2f} s CPU "
          f"(busy {cpu_bis / max(t_bis, 1e-9):.2f}); {per_zeta_bis:.2f} s per zeta, "
          f"{projected:.1f} s projected for all {zetas.size}")
    print(f"ratio   : bisection / (Tp*, Tp_g on {args.workers} threads) = {projected / t_star:.1f}x wall, "
          f"{projected_cpu / cpu_star:.1f}x CPU; bisection / (Tp*, Tp_g, 1 thread) = {projected / t_serial:.1f}x wall; "
          f"bisection / (+ Tp_b) = {projected / t_exact:.1f}x wall, {projected_cpu / cpu_exact:.1f}x CPU (same run)")
    print(f"{'zeta':>6} {'Tp* exact':>10} {'w_cusp':>8} {'Tp_g':>8} {'Tp_b':>8} {'bisect lo':>10} {'bisect hi':>10} "
          f"{'exact-mid':>10}")
    for r, b, _ in rows:
        star = "n/a" if not np.isfinite(r.tp_star) else f"{r.tp_star:.5f}"
        wc = "n/a" if not np.isfinite(r.w_cusp) else f"{r.w_cusp:.5f}"
        tg = "n/a" if not np.isfinite(r.tp_grazing) else f"{r.tp_grazing:.4f}"
        tb = "n/a" if not np.isfinite(r.tp_back_grazing) else f"{r.tp_back_grazing:.4f}"
        if b is None:
            print(f"{r.zeta:6.3f} {star:>10} {wc:>8} {tg:>8} {tb:>8}")
        else:
            mid = 0.5 * (b[0] + b[1])
            d = r.tp_star - mid if np.isfinite(r.tp_star) else np.nan
            print(f"{r.zeta:6.3f} {star:>10} {wc:>8} {tg:>8} {tb:>8} {b[0]:10.5f} {b[1]:10.5f} {d:10.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
