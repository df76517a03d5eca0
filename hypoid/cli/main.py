"""The ``hypoid`` command line: the parser and the entry point.

Subcommands live in their own modules (listed in :data:`COMMAND_MODULES`); each exposes
``register(subparsers)``, adding a parser whose ``func(args)`` runs it.  ``serve`` belongs to the
dashboard package (:mod:`hypoid.components.serve`), which imports Panel only when it runs.
"""
from __future__ import annotations

import argparse
import importlib
import re
import sys

from hypoid._version import __version__
from hypoid.cli.options import Parser, UsageError
from hypoid.model.errors import ValidationError

COMMAND_MODULES = ["hypoid.cli.run", "hypoid.cli.jumps", "hypoid.cli.branches", "hypoid.components.serve",
                   "hypoid.cli.convert", "hypoid.cli.report", "hypoid.cli.study", "hypoid.cli.boundary",
                   "hypoid.cli.basins"]


def build_parser() -> Parser:
    parser = Parser(prog="hypoid", description="Nonlinear hypoid/spur gear mesh dynamics: sweeps, jumps, impacts.")
    parser.add_argument("--version", action="version", version=f"hypoid {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:  # command module not shipped in this build
                continue
            raise
        mod.register(sub)
    return parser


_NEGATIVE_VALUE = re.compile(r"^-(\d+\.?\d*|\.\d+)(e[-+]?\d+)?(pi|π)?$", re.IGNORECASE)


def multi_value_options(parser) -> frozenset:
    """Option strings of every (sub)command that take more than one value (``--p-range LOW HIGH``)."""
    out = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            elif a.nargs not in (None, "?", 1):
                out.update(a.option_strings)
    return frozenset(out)


def join_negative_values(argv: list[str], multi: frozenset = frozenset()) -> list[str]:
    """``--phi-k -0.9pi`` -> ``--phi-k=-0.9pi``: argparse would read ``-0.9pi`` as an option.
    Options in ``multi`` take several values and are left alone (``--p-range=-2`` would give
    them one); argparse reads their plain negative numbers (``-2``, ``-24.17``) as values."""
    out = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if (a.startswith("--") and "=" not in a and a not in multi and i + 1 < len(argv)
                and _NEGATIVE_VALUE.match(argv[i + 1])):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv=None) -> int:
    try:
        parser = build_parser()
        argv = join_negative_values(list(sys.argv[1:] if argv is None else argv), multi_value_options(parser))
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            raise UsageError("hypoid: a command is required (try hypoid --help)")
        return int(args.func(args) or 0)
    except (UsageError, ValidationError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"error: {err.strerror or err}: {getattr(err, 'filename', '') or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
