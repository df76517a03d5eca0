"""``hypoid sweep`` and ``hypoid simulate``."""
from __future__ import annotations

import sys
from pathlib import Path

from hypoid.cli.options import (UsageError, add_case_options, add_output_option, add_progress_options,
                                add_solver_options, add_sweep_options, add_units_options, case_from_args, emit_json,
                                finite_float, solver_from_args, subcommand, sweep_from_args, units_from_args)

OUTPUT_TYPES = (".csv", ".nc", ".json")


def check_output(path: str, allowed=OUTPUT_TYPES, stdout_ok=True) -> None:
    if path == "-" and stdout_ok:
        return
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise UsageError(f"--output: unknown file type {suffix or path!r}; use one of {', '.join(allowed)}"
                         + (" or - for CSV on stdout" if stdout_ok else ""))
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--output: directory {str(parent)!r} does not exist")


def cmd_sweep(args) -> int:
    check_output(args.output)
    case, _, result = sweep_from_args(args)
    units = units_from_args(args, case)
    if args.output == "-":
        sys.stdout.write(result.to_csv(units=units))
    else:
        result.save(args.output, units=units)
    s = result.summary()
    force = units.fd_std
    physical = (f" = {force.to_display(s['max_std']):.0f} N (Fs {force.to_display(s['fs']):.0f} N; "
                f"ω/ωn = 1 is {units.frequency.to_display(1.0):.1f} Hz, {units.speed.to_display(1.0):.0f} rpm)"
                if units.is_physical else "")
    print(f"Tp {s['tp']:g}, zeta {s['zeta']:g}: {s['points']} points, max Fd STD {s['max_std']:.4f} "
          f"(Fs {s['fs']:.4f}){physical}, impacts {s['impacts']}, not converged {s['not_converged']}",
          file=sys.stderr)
    return 0


def cmd_simulate(args) -> int:
    from hypoid.solve.sweep import simulate

    check_output(args.output, allowed=(".csv",), stdout_ok=True)
    case = case_from_args(args)
    units = units_from_args(args, case)
    settings = solver_from_args(args)
    sim = simulate(case, args.w, from_w=args.from_w, w_step=args.w_step, periods=args.periods, settings=settings)
    if args.output == "-":
        sys.stdout.write(sim.to_csv(units=units))
    else:
        sim.to_csv(args.output, units=units)
        emit_json(sim.summary(units))
    return 0


def register(sub) -> None:
    p = subcommand(sub, "sweep", cmd_sweep,
                   "sweep the mesh frequency up and down; write CSV, netCDF or JSON")
    add_sweep_options(p)
    add_output_option(p, "FILE", "FILE.csv, FILE.nc, FILE.json, or - (CSV on stdout)")
    add_progress_options(p)
    p.add_argument("--samples", type=int, metavar="K",
                   help="stroboscopic samples (p, p' at t = kT) kept per point for the bifurcation diagram, "
                        "in .nc and .json output (default 32; 0: none)")
    add_units_options(p)

    p = subcommand(sub, "simulate", cmd_simulate,
                   "steady time history at one frequency (t, p, dp, fd)")
    add_case_options(p)
    p.add_argument("--w", type=finite_float, required=True, help="mesh frequency")
    p.add_argument("--from", dest="from_w", type=finite_float, metavar="W0",
                   help="reach the branch by sweeping from W0 to W first")
    p.add_argument("--w-step", type=finite_float, default=0.01, help="continuation step for --from (default 0.01)")
    p.add_argument("--periods", type=int, default=8, help="mesh periods to record (default 8)")
    add_solver_options(p)
    add_units_options(p)
    add_output_option(p, "FILE.csv")
