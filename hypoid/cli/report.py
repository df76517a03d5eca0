"""``hypoid report``: the case report (``--load``) or the paper reproduction (``--paper``) as one
self-contained offline HTML file."""
from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

from hypoid.cli.options import (UsageError, add_output_option, add_sweep_options, add_units_options, case_from_args,
                                frequencies_from_args, solver_from_args, subcommand, table_from_args, units_from_args)


def check_output(path: str) -> None:
    if Path(path).suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--output: expected an .html file, got {path!r}")
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"--output: directory {str(parent)!r} does not exist")


def cmd_report(args) -> int:
    check_output(args.output)
    t0 = time.perf_counter()
    settings = solver_from_args(args)
    w = frequencies_from_args(args)
    if args.paper:
        if args.load is not None:
            raise UsageError("--paper runs the paper's own loads; drop --load")
        if args.direction != "both":
            raise UsageError("--paper sweeps both directions; drop --direction")
        if args.units != "dimensionless" or args.system is not None:
            raise UsageError("--paper shows the paper's dimensionless figures; drop --units / --system")
        if args.table is not None:
            raise UsageError("--paper uses the paper's own Table 2; drop --table")
        from hypoid.reporting.paper import reproduce
        from hypoid.reporting.paper_page import paper_report

        rep = reproduce(w, settings)
        paper_report(rep, path=args.output)
        ok = sum(c.agrees for c in rep.claims)
        print(f"paper reproduction: {ok} of {len(rep.claims)} claims reproduced -> {args.output} "
              f"({Path(args.output).stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        return 0
    if args.load is None and args.system is None:
        raise UsageError("--load is required (or --system with --units physical, or --paper for the paper "
                         "reproduction)")
    from hypoid.reporting.case_report import case_report
    from hypoid.model.tables import default_table

    table = table_from_args(args) or default_table()
    case = case_from_args(args, table=table)
    units = units_from_args(args, case)
    # the parsed options, not sys.argv: the same whether run as a program or through main(argv)
    command = "hypoid report " + " ".join(
        f"--{k.replace('_', '-')}" + ("" if v is True else f" {shlex.quote(str(v))}")
        for k, v in vars(args).items()
        if k not in ("func", "command", "paper") and v not in (None, False) and (k, v) != ("units", "dimensionless"))
    if args.map_loads != 0 and args.map_loads < 2:
        raise UsageError(f"--map-loads: expected 0 (no map) or at least 2 loads, got {args.map_loads}")
    case_report(case, w, settings, direction=args.direction, path=args.output, command=command, units=units,
                mesh_table=table.describe(), operating_map=args.map_loads > 0, map_loads=args.map_loads,
                table=table)
    print(f"case report Tp {case.tp:g}, zeta {case.zeta:g} -> {args.output} "
          f"({Path(args.output).stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = subcommand(sub, "report", cmd_report,
                   "write an offline, interactive HTML report of a case (--load) or of the "
                   "paper reproduction (--paper)")
    add_sweep_options(p)
    add_units_options(p)  # --load optional: --paper or --system replaces it
    p.add_argument("--paper", action="store_true",
                   help="reproduce Wang & Lim (2011): Figs 2-5, 7-9 and the claims table (the sweep grid and "
                        "solver options apply; the defaults are the paper's grid)")
    p.add_argument("--map-loads", type=int, default=12, metavar="N",
                   help="the operating map over N loads of the table's range, with the exact boundary curves "
                        "(default 12; 0: no map)")
    add_output_option(p, "FILE.html")
