"""``hypoid branches``: periodic-orbit branches (stable and unstable) and their bifurcations."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from hypoid.cli.options import (UsageError, add_case_options, add_output_option, add_steps_option, case_from_args,
                                finite_float, subcommand)

OUTPUT_TYPES = (".json", ".nc")


def _check_args(args) -> None:
    suffix = Path(args.output).suffix.lower()
    if suffix not in OUTPUT_TYPES:
        raise UsageError(f"--output: unknown file type {suffix or args.output!r}; use .json or .nc")
    parent = Path(args.output).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--output: directory {str(parent)!r} does not exist")
    if not 1e-3 <= args.w_min < args.w_max <= 100.0:
        raise UsageError(f"--w-min/--w-max: need 0.001 <= w_min < w_max <= 100, got {args.w_min:g}, {args.w_max:g}")
    if not 1 <= args.max_period <= 8:
        raise UsageError(f"--max-period: expected 1..8, got {args.max_period}")
    if args.steps_per_period is not None and not 16 <= args.steps_per_period <= 65536:
        raise UsageError(f"--steps-per-period: expected 16..65536, got {args.steps_per_period}")
    if args.seed_step is not None and not (math.isfinite(args.seed_step)
                                           and 0 < args.seed_step <= args.w_max - args.w_min):
        raise UsageError(f"--seed-step: must be in (0, w_max - w_min], got {args.seed_step:g}")


def cmd_branches(args) -> int:
    from hypoid.analysis.continuation import compute_branches
    from hypoid.solve.settings import resolve_settings

    _check_args(args)
    case = case_from_args(args)
    settings = resolve_settings(steps_per_period=args.steps_per_period)
    result = compute_branches(case, args.w_min, args.w_max, settings=settings, seed_step=args.seed_step,
                              max_period=args.max_period)
    result.save(args.output)
    folds = ", ".join(f"{w:.5f}" for w in result.folds()) or "none"
    others = [b for b in result.bifurcations if b.type != "fold"]
    extra = "".join(f"; {b.type} at {b.w:.5f} (period {b.orbit.n_periods})" for b in others)
    n_unstable = sum(int(not o.stable) for b in result.branches for o in b.points)
    n_points = sum(len(b.points) for b in result.branches)
    hidden = "".join(f"; stable response no sweep reaches at w {r.describe()}" for r in result.unreached())
    print(f"Tp {case.tp:g}, zeta {case.zeta:g}: {len(result.branches)} branches, {n_points} orbits "
          f"({n_unstable} unstable); folds at {folds}{extra}{hidden}", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = subcommand(sub, "branches", cmd_branches,
                   "periodic orbits by shooting and continuation: stable and unstable "
                   "branches, folds, period doublings; write JSON or netCDF")
    add_case_options(p)
    p.add_argument("--w-min", type=finite_float, required=True, help="lowest mesh frequency")
    p.add_argument("--w-max", type=finite_float, required=True, help="highest mesh frequency")
    p.add_argument("--max-period", type=int, default=2,
                   help="follow branches of period up to this many mesh cycles (default 2)")
    p.add_argument("--seed-step", type=finite_float,
                   help="frequency step of the seeding sweeps (default (w_max - w_min) / 100)")
    add_steps_option(p)
    add_output_option(p, "FILE", "FILE.json or FILE.nc")
