"""Issue #15's speed targets as ratios against a previous release, measured in the same run.

The previous release is any git ref (tag or commit) of this repository: it is checked out once
into a ``git worktree`` (``benchmarks/.release-<ref>``, re-used by later runs) and each tree is
timed in its own worker process (``PYTHONPATH`` = that tree), the workers alternating round by
round so the machine's load drifts over both alike.  Per quantity the best round is kept.

Measured per tree (warm: every worker first runs each task once):

* ``work_unit``: Tp 2.01, w 0.10..2.50 step 0.01, up and down (482 points);
* ``tp099``: the same grid at Tp 0.99;
* ``jumps``: ``find_jumps`` (refined) on the Tp 2.01 sweep -- also the dashboard's default case,
  so ``work_unit + jumps`` is its in-process sweep-plus-jumps time;
* ``map_cell``: boundary-map cells (one sweep up and down + refined jumps, one core), at a few
  (Tp, zeta) of the 30 x 20 map; the full map's time on 2 cores is extrapolated from them.

Also checked: the current tree's sweeps (``accelerate=False`` and the default) against the
previous release's -- the same impact types, periods and status, and the worst relative
difference in Fd STD / mean (rounding level since #15's tabulation; bit for bit before).

Wall times and process CPU times are both printed (CPU is steadier on a shared machine).

Run: ``python benchmarks/bench_release.py --base 77cac78 [--rounds 3]``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAP_CELLS = [(1.2, 0.02), (2.0, 0.04), (2.6, 0.06), (3.2, 0.08)]

WORKER = r'''
import json, sys, time
import numpy as np
import hypoid
try:  # the layered package (0.2 on)
    from hypoid.analysis.boundary_map import boundary_cell
except ImportError:  # 0.1: one flat package
    from hypoid.boundary import boundary_cell
find_jumps, SolverSettings = hypoid.find_jumps, hypoid.SolverSettings

out_npz, tasks = sys.argv[1], sys.argv[2].split(",")
g = hypoid.frequency_grid()
c201, c099 = hypoid.LoadCase.from_table(2.01), hypoid.LoadCase.from_table(0.99)
plain = {}
if "accelerate" in SolverSettings.param:
    plain = {"settings": SolverSettings(accelerate=False)}

cpu = {}

def best(f, n=3, key=None):
    """Best wall time of n warm runs; the best process CPU time goes to cpu[key]."""
    f()
    b = c = float("inf")
    for _ in range(n):
        t, u = time.perf_counter(), time.process_time(); f()
        b, c = min(b, time.perf_counter() - t), min(c, time.process_time() - u)
    if key:
        cpu[key + "_cpu"] = c
    return b

res = {}
if "sweeps" in tasks:
    res["work_unit"] = best(lambda: hypoid.sweep(c201), key="work_unit")
    res["tp099"] = best(lambda: hypoid.sweep(c099), key="tp099")
    r = hypoid.sweep(c201)
    res["jumps"] = best(lambda: find_jumps(r, refine=True), 2, key="jumps")
    res["jump_w"] = [j.w for j in find_jumps(r, refine=True).jumps]
    arrays = {}
    for name, case in (("tp201", c201), ("tp099", c099)):
        for tag, kw in (("default", {}), ("plain", plain)):
            ds = hypoid.sweep(case, **kw).dataset
            for col in ("fd_std", "fd_mean", "impact", "period", "status"):
                arrays[f"{name}_{tag}_{col}"] = ds[col].values
    np.savez(out_npz, **arrays)
if "map" in tasks:
    cells = json.loads(sys.argv[3])
    ts, cs = [], []
    for tp, z in cells:
        case = hypoid.LoadCase.from_table(tp, zeta=z)
        ts.append(best(lambda: boundary_cell(case, g, SolverSettings(), refine=True), 1, key="cell"))
        cs.append(cpu["cell_cpu"])
    res["map_cell"] = float(np.mean(ts))
    res["map_cell_cpu"] = float(np.mean(cs))
res.update({k: v for k, v in cpu.items() if k != "cell_cpu"})
print(json.dumps(res))
'''


def worktree(ref: str) -> Path:
    """A checkout of ``ref`` next to this tree (created once, then re-used)."""
    path = ROOT / "benchmarks" / f".release-{ref}"
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), ref],
                       check=True, capture_output=True)
    return path


def run_worker(tree: Path, tasks: str, npz: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", WORKER, str(npz), tasks, json.dumps(MAP_CELLS)],
                         env=env, capture_output=True, text=True, check=True, cwd=str(tree))
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(prev, cur, tag: str) -> tuple[bool, float]:
    """The current tree's ``tag`` sweeps against the previous release's: equal impact types,
    periods and status, and the worst relative difference in Fd STD / mean at converged points."""
    worst = 0.0
    flags_equal = True
    for name in ("tp201", "tp099"):
        ok = prev[f"{name}_default_status"] == 0
        for col in ("fd_std", "fd_mean"):
            a, b = prev[f"{name}_{tag}_{col}"][ok], cur[f"{name}_{tag}_{col}"][ok]
            worst = max(worst, float(np.max(np.abs(a - b) / np.abs(a))))
        for col in ("impact", "period", "status"):
            flags_equal &= bool(np.array_equal(prev[f"{name}_{tag}_{col}"], cur[f"{name}_{tag}_{col}"]))
    return flags_equal, worst


def cpu_ratio(p: dict, c: dict, key: str) -> str:
    """Process CPU times (both threads of a two-branch sweep) and their ratio, where measured:
    on a machine shared with other jobs they are steadier than the wall times."""
    k = key + "_cpu"
    if k not in p or k not in c:
        return "n/a"
    return f"{p[k] * 1e3:.1f} -> {c[k] * 1e3:.1f} ms, {p[k] / c[k]:.2f}x"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git ref of the previous release (tag or commit)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-map", action="store_true", help="skip the boundary-map cells")
    args = ap.parse_args(argv)
    trees = {"previous": worktree(args.base), "current": ROOT}
    tasks = "sweeps" if args.no_map else "sweeps,map"
    best: dict = {k: {} for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        npz = {k: Path(tmp) / f"{k}.npz" for k in trees}
        for rnd in range(args.rounds):
            for name, tree in trees.items():
                r = run_worker(tree, tasks, npz[name])
                for key, val in r.items():
                    if isinstance(val, float):
                        best[name][key] = min(best[name].get(key, np.inf), val)
                    else:
                        best[name][key] = val
        prev, cur = (np.load(npz[k]) for k in ("previous", "current"))
        bitwise = all(np.array_equal(prev[k], cur[k], equal_nan=True)
                      for k in cur.files if "_plain_" in k)
        agreement = {tag: compare(prev, cur, tag) for tag in ("plain", "default")}

    p, c = best["previous"], best["current"]
    print(f"previous release: {args.base} (git worktree {trees['previous'].name}); current: {ROOT.name}")
    print(f"{'':34s}{'previous':>11s}{'current':>11s}{'speed-up':>10s}")
    rows = [("work unit Tp 2.01 (482 points)", "work_unit"), ("Tp 0.99 sweep (482 points)", "tp099"),
            ("find_jumps on the Tp 2.01 sweep", "jumps")]
    for label, key in rows:
        print(f"{label:34s}{p[key] * 1e3:9.1f}ms{c[key] * 1e3:9.1f}ms{p[key] / c[key]:9.2f}x"
              f"   (CPU: {cpu_ratio(p, c, key)})")
    dash_p, dash_c = p["work_unit"] + p["jumps"], c["work_unit"] + c["jumps"]
    print(f"{'dashboard default: sweep + jumps':34s}{dash_p * 1e3:9.1f}ms{dash_c * 1e3:9.1f}ms{dash_p / dash_c:9.2f}x")
    if "map_cell" in p:
        n_cells = 30 * 20
        print(f"{'boundary-map cell (mean of %d)' % len(MAP_CELLS):34s}{p['map_cell'] * 1e3:9.1f}ms"
              f"{c['map_cell'] * 1e3:9.1f}ms{p['map_cell'] / c['map_cell']:9.2f}x   (CPU: {cpu_ratio(p, c, 'map_cell')})")
        print(f"{'30 x 20 map on 2 cores (extrap.)':34s}{p['map_cell'] * n_cells / 2:10.1f}s"
              f"{c['map_cell'] * n_cells / 2:10.1f}s")
    print(f"located jumps (Tp 2.01): previous {p['jump_w']}, current {c['jump_w']}")
    print(f"accelerate=False equals the previous release bit for bit: {bitwise}")
    for tag, label in (("plain", "accelerate=False"), ("default", "accelerated")):
        flags_equal, worst = agreement[tag]
        print(f"{label} vs previous: same impact/period/status {flags_equal}, "
              f"worst relative difference in Fd STD/mean {worst:.1e}")


if __name__ == "__main__":
    main()
