"""``hypoid basins``: which stable response each initial state reaches at one mesh frequency."""
from __future__ import annotations

import sys
from pathlib import Path

from hypoid.cli.options import (UsageError, add_case_options, add_output_option, add_progress_options, case_from_args,
                                finite_float, progress_bar, show_progress, subcommand)
from hypoid.cli.study import add_backend_options, runner_from_args

OUTPUT_TYPES = (".nc",)


def _check_args(args) -> None:
    suffix = Path(args.output).suffix.lower()
    if suffix not in OUTPUT_TYPES:
        raise UsageError(f"--output: unknown file type {suffix or args.output!r}; use .nc")
    parent = Path(args.output).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--output: directory {str(parent)!r} does not exist")
    if not 2 <= args.grid <= 4000:
        raise UsageError(f"--grid: expected 2..4000 start states per axis, got {args.grid}")
    if not 1 <= args.max_periods <= 1_000_000:
        raise UsageError(f"--max-periods: expected 1..1000000, got {args.max_periods}")
    for name in ("p_range", "v_range"):
        r = getattr(args, name)
        if r is not None and not r[0] < r[1]:
            raise UsageError(f"--{name.replace('_', '-')}: need LOW < HIGH, got {r[0]:g} {r[1]:g}")


def cmd_basins(args) -> int:
    from hypoid.analysis.basins import LABEL_NAMES, basins

    _check_args(args)
    case = case_from_args(args)
    runner = runner_from_args(args)
    cells = -(-args.grid // 8)
    with progress_bar(cells, "basins", enabled=show_progress(args), unit="cell") as bar:
        ds = basins(case, args.w, grid=args.grid, p_range=args.p_range, v_range=args.v_range,
                    max_periods=args.max_periods, runner=runner, progress=bar.update)
    ds.to_netcdf(args.output)
    parts = [f"{int(ds.n_periods[k])}-periodic {ds.impact.values[k]} (Fd STD {float(ds.fd_std[k]):.3g}, "
             f"{ds.source.values[k]}) {100 * float(ds.fraction[k]):.1f} %" for k in range(ds.sizes["attractor"])]
    parts += [f"{name} {100 * float(ds.attrs['fraction_' + name]):.1f} %" for name in LABEL_NAMES.values()]
    print(f"Tp {case.tp:g}, zeta {case.zeta:g}, w {args.w:g}: {args.grid} x {args.grid} starts; "
          + "; ".join(parts), file=sys.stderr)
    return 0


def register(sub) -> None:
    p = subcommand(sub, "basins", cmd_basins,
                   "basins of attraction at one mesh frequency: the stable response each "
                   "initial state (p0, p0') reaches; write netCDF")
    add_case_options(p)
    p.add_argument("--w", type=finite_float, required=True, help="mesh frequency")
    p.add_argument("--grid", type=int, default=200, help="start states per axis (default 200)")
    p.add_argument("--p-range", type=finite_float, nargs=2, metavar=("LOW", "HIGH"),
                   help="p0 range (default: around all attractors)")
    p.add_argument("--v-range", type=finite_float, nargs=2, metavar=("LOW", "HIGH"),
                   help="p0' range (default: around all attractors)")
    p.add_argument("--max-periods", type=int, default=2000,
                   help="mesh periods per start before it counts as 'other' (default 2000)")
    add_progress_options(p)
    add_backend_options(p)
    add_output_option(p, "FILE.nc")
