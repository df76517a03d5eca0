"""Options shared by the ``hypoid`` subcommands: the case, the sweep, the solver, the units.

Defined here once; each subcommand module (:mod:`hypoid.cli.main` lists them) adds the groups it
needs.  Bad input raises :class:`UsageError` (exit status 2, one line on stderr).
"""
from __future__ import annotations

import argparse
import json
import re
import sys


_PHASE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)?\s*(pi|π)?\s*$")


class UsageError(Exception):
    """A command-line usage problem (exit status 2)."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def phase(text: str) -> float:
    """A phase in radians, or with a ``pi`` suffix (``0.25pi``, ``-pi``)."""
    import math

    m = _PHASE.match(str(text))
    if not m or (m.group(1) is None and m.group(2) is None):
        raise argparse.ArgumentTypeError(f"invalid phase {text!r} (radians, or e.g. 0.25pi)")
    value = float(m.group(1)) if m.group(1) is not None else 1.0
    value = value * math.pi if m.group(2) else value
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"invalid phase {text!r}")
    return value


def finite_float(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def subcommand(sub, name: str, func, help: str) -> argparse.ArgumentParser:
    """The parser of subcommand ``name``, which runs ``func(args)``."""
    p = sub.add_parser(name, help=help)
    p.set_defaults(func=func)
    return p


def add_case_options(p: argparse.ArgumentParser, load_required: bool = True) -> None:
    g = p.add_argument_group("load case")
    g.add_argument("--load", type=finite_float, required=load_required, metavar="TP",
                   help="dimensionless load Tp; mesh parameters from Table 2 or --table (interpolated between rows)")
    g.add_argument("--zeta", type=finite_float, help="mesh damping ratio (default 0.04)")
    g.add_argument("--extrapolate", action="store_true",
                   help="allow Tp outside the mesh table's load range (Table 2: 0.99..3.27)")
    add_table_option(g)
    g.add_argument("--eta", type=finite_float, help="override eta")
    for flag, (q, what) in {"--lpa": ("lambda_p", "a"), "--phi-p": ("lambda_p", "phi"),
                            "--lga": ("lambda_g", "a"), "--phi-g": ("lambda_g", "phi"),
                            "--ka": ("k", "a"), "--phi-k": ("k", "phi"),
                            "--ea": ("e", "a"), "--phi-e": ("e", "phi")}.items():
        g.add_argument(flag, type=phase if what == "phi" else finite_float,
                       help=f"override the first-harmonic {'phase (rad, or 0.25pi)' if what == 'phi' else 'amplitude'} of {q}")


def add_table_option(g) -> None:
    """``--table``: the mesh parameters against load from a file instead of the paper's Table 2."""
    g.add_argument("--table", metavar="FILE.csv|json",
                   help="tooth-contact table in Table 2's format (tp, eta, <q>_a<n>, <q>_phase<n>_pi): the mesh "
                        "harmonics and eta against load, interpolated between its rows (default: the paper's "
                        "Table 2)")


def table_from_args(args):
    """The :class:`~hypoid.model.tables.MeshTable` of ``--table`` (None without it: Table 2).  A bad file
    is a ValidationError naming the file, row and column (one line, exit 2)."""
    path = getattr(args, "table", None)
    if path is None:
        return None
    from hypoid.model.tables import MeshTable

    return MeshTable.read(path)


def optional_load(p: argparse.ArgumentParser) -> None:
    """Make the shared ``--load`` optional on ``p`` (another option supplies the load there).

    argparse offers no public way to relax an added argument, so the action is edited."""
    for action in p._actions:
        if action.dest == "load":
            action.required = False


def add_units_options(p: argparse.ArgumentParser) -> None:
    """``--units`` and ``--system``; with a system file the load comes from its torque."""
    g = p.add_argument_group("units")
    g.add_argument("--units", choices=["dimensionless", "physical"], default="dimensionless",
                   help="physical: mesh frequency in Hz and pinion rpm, forces in N, transmission error in "
                        "µm, time in ms (default: the model's dimensionless quantities)")
    g.add_argument("--system", metavar="FILE.json",
                   help="with --units physical: the gear pair in SI (ip, ig, lambda_pm, lambda_gm, kmm, "
                        "backlash, torque, pinion_teeth[, zeta]); it sets Tp, eta and zeta (a --table then gives "
                        "only the mesh harmonics, at that Tp). Default: the paper's Table 1 pair (assumed kmm "
                        "2e8 N/m, b 50 µm) at --load")
    optional_load(p)


def system_from_args(args):
    """The :class:`~hypoid.model.units.PhysicalSystem` of ``--system`` (None without it)."""
    path = getattr(args, "system", None)
    if path is None:
        return None
    if args.units != "physical":
        raise UsageError("--system needs --units physical")
    for flag, value in (("--load", args.load), ("--zeta", args.zeta), ("--eta", args.eta)):
        if value is not None:
            raise UsageError(f"{flag} conflicts with --system: the system file sets Tp (from its torque), "
                             "eta and zeta")
    from hypoid.model.units import PhysicalSystem

    return PhysicalSystem.from_file(path)


def units_from_args(args, case):
    """The :class:`~hypoid.model.display.DisplayUnits` of ``--units`` / ``--system`` for ``case``."""
    from hypoid.model.display import resolve_units

    return resolve_units(getattr(args, "units", None), system_from_args(args), tp=case.tp)


def add_steps_option(g) -> None:
    g.add_argument("--steps-per-period", type=int, metavar="N", help="RK4 steps per mesh period (default 256)")


def add_output_option(p: argparse.ArgumentParser, metavar: str, help: str | None = None) -> None:
    """The required ``--output`` / ``-o`` of every subcommand that writes a file."""
    p.add_argument("--output", "-o", required=True, metavar=metavar, help=help)


def add_progress_options(p: argparse.ArgumentParser) -> None:
    """``--progress`` / ``--no-progress``; with neither, :func:`show_progress` asks whether stderr is a terminal."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", action="store_true", default=None, help="show a progress bar on stderr")
    g.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def add_solver_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("solver")
    g.add_argument("--method", choices=["rk4", "dopri5"], default="rk4")
    add_steps_option(g)
    g.add_argument("--rtol", type=finite_float, help="dopri5 relative tolerance")
    g.add_argument("--max-periods", type=int, help="maximum transient periods per point")


def add_sweep_options(p: argparse.ArgumentParser) -> None:
    add_case_options(p)
    g = p.add_argument_group("sweep")
    g.add_argument("--w-min", type=finite_float, default=0.1, help="lowest frequency (default 0.1)")
    g.add_argument("--w-max", type=finite_float, default=2.5, help="highest frequency (default 2.5)")
    g.add_argument("--w-step", type=finite_float, default=0.01, help="frequency step (default 0.01)")
    g.add_argument("--direction", choices=["up", "down", "both"], default="both")
    add_solver_options(p)


def case_from_args(args, table=None):
    """The load case of the shared options; ``table``: the ``--table`` already read, if it was."""
    from hypoid.model.case import LoadCase

    system = system_from_args(args)
    if system is None and args.load is None:
        raise UsageError("--load is required" + (" (or --units physical --system FILE.json)"
                                                 if hasattr(args, "system") else ""))
    table = table_from_args(args) if table is None else table
    if system is not None:  # the system's Tp, eta and zeta; the table's harmonics at that Tp
        case = system.load_case(table=table, extrapolate=args.extrapolate)
    else:
        case = LoadCase.from_table(args.load, zeta=0.04 if args.zeta is None else args.zeta,
                                   extrapolate=args.extrapolate, table=table)
    over = {}
    if args.eta is not None:
        over["eta"] = args.eta
    for q, fa, fp in (("lambda_p", "lpa", "phi_p"), ("lambda_g", "lga", "phi_g"), ("k", "ka", "phi_k"),
                      ("e", "ea", "phi_e")):
        a, ph = getattr(args, fa), getattr(args, fp)
        if a is not None or ph is not None:
            s = getattr(case.mesh, q)
            amps, phs = list(s.amplitudes), list(s.phases)
            if a is not None:
                amps[0] = a
            if ph is not None:
                phs[0] = ph
            over[q] = (amps, phs)
    return case.copy(**over) if over else case


def solver_from_args(args):
    from hypoid.solve.settings import resolve_settings

    return resolve_settings(method=args.method, steps_per_period=args.steps_per_period, rtol=args.rtol,
                            max_periods=args.max_periods, samples=getattr(args, "samples", None))


def frequencies_from_args(args):
    from hypoid.solve.sweep import frequency_grid

    return frequency_grid(args.w_min, args.w_max, args.w_step)


def progress_bar(total: int, desc: str, enabled: bool = True, unit: str = "pt"):
    """A tqdm bar on stderr (disabled when stderr is not a terminal unless forced)."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not enabled, leave=False)


def show_progress(args) -> bool:
    """``--progress`` / ``--no-progress`` when given, else whether stderr is a terminal."""
    flag = getattr(args, "progress", None)
    return flag if flag is not None else sys.stderr.isatty()


def sweep_from_args(args):
    """The case, the solver settings and the up/down sweep the shared options describe."""
    from hypoid.solve.sweep import sweep

    case = case_from_args(args)
    settings = solver_from_args(args)
    w = frequencies_from_args(args)
    n_dirs = 2 if args.direction == "both" else 1
    with progress_bar(w.size * n_dirs, "sweep", enabled=show_progress(args)) as bar:
        result = sweep(case, w, direction=args.direction, settings=settings, progress=bar.update)
    return case, settings, result


def emit_json(obj) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
