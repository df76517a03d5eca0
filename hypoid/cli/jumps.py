"""``hypoid jumps`` (jumps of one case, JSON) and ``hypoid map`` (boundary / regime maps, netCDF)."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from hypoid.cli.options import (UsageError, add_output_option, add_progress_options, add_solver_options,
                                add_sweep_options, add_table_option, add_units_options, finite_float, progress_bar,
                                show_progress, solver_from_args, subcommand, sweep_from_args, table_from_args,
                                units_from_args)
from hypoid.cli.study import add_backend_options, runner_from_args


def check_output(path: str, suffix: str, stdout_ok: bool) -> None:
    if path == "-" and stdout_ok:
        return
    if Path(path).suffix.lower() != suffix:
        raise UsageError(f"--output: expected a {suffix} file, got {path!r}")
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--output: directory {str(parent)!r} does not exist")


def value_grid(text: str) -> np.ndarray:
    """``LO:HI:N`` (N values, ends included) or a single number."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            values = np.array([float(parts[0])])
        elif len(parts) == 3:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise argparse.ArgumentTypeError(f"{text!r}: N must be >= 1")
            if n > 1 and not hi > lo:
                raise argparse.ArgumentTypeError(f"{text!r}: HI must exceed LO")
            values = np.linspace(lo, hi, n) if n > 1 else np.array([lo])
        else:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid grid {text!r} (LO:HI:N or a number)") from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"invalid grid {text!r}: values must be finite")
    return np.round(values, 12)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def cmd_jumps(args) -> int:
    from hypoid.analysis.jumps import find_jumps

    check_output(args.output, ".json", stdout_ok=True)
    if not (math.isfinite(args.tol) and args.tol > 0):
        raise UsageError(f"--tol: must be > 0, got {args.tol}")
    case, settings, result = sweep_from_args(args)
    units = units_from_args(args, case)
    analysis = find_jumps(result, refine=not args.no_refine, tol=args.tol)
    text = json.dumps(analysis.to_dict(units), default=_json_default, indent=1)
    if args.output == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(args.output).write_text(text + "\n")
    where = (lambda w: f"{w:.4f} ({units.frequency.text(w)} Hz)") if units.is_physical else (lambda w: f"{w:.4f}")
    kinds = ", ".join(f"{j.branch} {j.kind} at {where(j.w)}" for j in analysis.jumps) or "none"
    print(f"Tp {case.tp:g}, zeta {case.zeta:g}: max STD / Fs {analysis.max_std_over_fs:.3f}, "
          f"jumps: {kinds}; criterion {'agrees' if analysis.criterion_agrees else 'DISAGREES'}", file=sys.stderr)
    return 0


def cmd_map(args) -> int:
    from hypoid.analysis.boundary_map import add_refined_critical_load, boundary_map
    from hypoid.analysis.operating_map import regime_map
    from hypoid.solve.sweep import frequency_grid

    check_output(args.output, ".nc", stdout_ok=False)
    if not (math.isfinite(args.tol) and args.tol > 0):
        raise UsageError(f"--tol: must be > 0, got {args.tol}")
    if args.tp_star_tol is not None and not (math.isfinite(args.tp_star_tol) and args.tp_star_tol > 0):
        raise UsageError(f"--tp-star-tol: must be > 0, got {args.tp_star_tol}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    table = table_from_args(args)  # a bad table is refused before a cluster starts
    runner = runner_from_args(args)  # --backend local|dask [--scheduler] [--workers]
    settings = solver_from_args(args)
    w = frequency_grid(args.w_min, args.w_max, args.w_step)
    tps, zetas = args.tp, args.zeta
    show = show_progress(args)
    if args.regime:
        if zetas.size != 1:
            raise UsageError("--zeta: the regime map takes one damping ratio")
        with progress_bar(tps.size, "regime map", enabled=show, unit="cell") as bar:
            ds = regime_map(tps, float(zetas[0]), w, settings, progress=bar.update, max_workers=args.workers,
                            extrapolate=args.extrapolate, runner=runner, table=table)
        _name_table(ds, table).to_netcdf(args.output)
        print(f"regime map: {tps.size} loads x {w.size} frequencies at zeta {zetas[0]:g} -> {args.output}",
              file=sys.stderr)
        return 0
    with progress_bar(tps.size * zetas.size, "boundary map", enabled=show, unit="cell") as bar:
        ds = boundary_map(tps, zetas, w, settings, refine=not args.no_refine, tol=args.tol, progress=bar.update,
                          max_workers=args.workers, extrapolate=args.extrapolate, runner=runner, table=table)
    lo_name, hi_name = "tp_star_lo", "tp_star_hi"
    if args.tp_star_tol is not None:
        ds = add_refined_critical_load(ds, w, settings, tol_tp=args.tp_star_tol, extrapolate=args.extrapolate,
                                       table=table)
        lo_name, hi_name = "tp_star_refined_lo", "tp_star_refined_hi"
    _name_table(ds, table).to_netcdf(args.output)
    stars = ", ".join(f"zeta {z:g}: Tp* in ({lo:g}, {hi:g})"
                      for z, lo, hi in zip(ds["zeta"].values, ds[lo_name].values, ds[hi_name].values))
    print(f"boundary map: {tps.size} x {zetas.size} cells -> {args.output}; {stars}", file=sys.stderr)
    return 0


def _name_table(ds, table):
    """The map with the mesh table it was computed from in its attributes (Table 2 by default)."""
    from hypoid.model.tables import default_table

    ds.attrs["mesh_table"] = (table or default_table()).describe()
    return ds


def register(sub) -> None:
    p = subcommand(sub, "jumps", cmd_jumps,
                   "detect, classify and locate the jumps of one case; write JSON")
    add_sweep_options(p)
    p.add_argument("--tol", type=finite_float, default=1e-3, help="jump location tolerance |dw| (default 1e-3)")
    p.add_argument("--no-refine", action="store_true", help="judge jumps from the sweep grid only (no location)")
    add_output_option(p, "FILE.json", "FILE.json, or - for stdout")
    add_progress_options(p)
    add_units_options(p)  # physical: the located frequencies also in Hz and rpm, STD and Fs in N

    p = subcommand(sub, "map", cmd_map,
                   "boundary map over (Tp, zeta), or with --regime the impact map over (w, Tp)")
    p.add_argument("--tp", type=value_grid, required=True, metavar="LO:HI:N", help="loads (N values, ends included)")
    p.add_argument("--zeta", type=value_grid, default=np.array([0.04]), metavar="LO:HI:M",
                   help="damping ratios (default 0.04; one value for --regime)")
    p.add_argument("--regime", action="store_true", help="impact type per branch over (w, Tp) instead")
    p.add_argument("--extrapolate", action="store_true",
                   help="allow Tp outside the mesh table's load range (Table 2: 0.99..3.27)")
    add_table_option(p)
    p.add_argument("--w-min", type=finite_float, default=0.1, help="lowest frequency (default 0.1)")
    p.add_argument("--w-max", type=finite_float, default=2.5, help="highest frequency (default 2.5)")
    p.add_argument("--w-step", type=finite_float, default=0.01, help="frequency step (default 0.01)")
    p.add_argument("--tol", type=finite_float, default=1e-3, help="jump location tolerance (default 1e-3)")
    p.add_argument("--no-refine", action="store_true", help="judge jumps from the grid only")
    p.add_argument("--tp-star-tol", type=finite_float, metavar="DTP",
                   help="also narrow each bracketed Tp* by bisection on Tp to DTP (extra sweeps)")
    add_backend_options(p)
    add_solver_options(p)
    add_output_option(p, "FILE.nc")
    add_progress_options(p)
