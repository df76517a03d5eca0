"""``hypoid boundary``: the exact jump / linear boundary (issue #16), JSON or netCDF.

* ``hypoid boundary --zeta 0.01:0.1:19 --output curve.json`` -- Tp*(zeta) (the cusp where the
  jumps end, with its frequency) and Tp_g(zeta) (the grazing load: linear at every frequency
  above it) over the damping ratios;
* ``hypoid boundary --load 2.01 --parameter zeta --output z.json`` -- zeta*, the damping at which
  this load stops jumping, and zeta_g;
* with both, the back-side grazing value (Tp_b, zeta_b): the top of the curve where the stable
  orbits first touch the back flank (p_min = -1): above it no double-sided impacts;
* ``--fixed-mesh``: the case's own mesh (the table's at ``--load``) held fixed while Tp varies,
  instead of the table's load-dependent mesh; ``--units physical``: torques in N·m, mesh
  frequencies in Hz and pinion rpm as well.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from hypoid.cli.options import (UsageError, add_output_option, add_steps_option, add_table_option, finite_float,
                                subcommand, table_from_args)
from hypoid.cli.jumps import check_output, value_grid
from hypoid.model.units import PhysicalSystem
import xarray as xr
from hypoid.analysis import exact_boundary as xb
from hypoid.model.case import LoadCase
from hypoid.solve.settings import resolve_settings


def _units(args):
    """The gear pair of ``--units physical`` (``--system`` or the paper's Table 1 pair)."""
    if args.units != "physical":
        if args.system is not None:
            raise UsageError("--system needs --units physical")
        return None

    if args.system is None:
        return PhysicalSystem()
    return PhysicalSystem.from_file(args.system)


def _physical(row: dict, system) -> dict:
    """Add N·m, Hz and rpm fields to one critical-value row."""
    if system is None:
        return row
    out = dict(row)

    def torque(tp):
        return None if tp is None else float(system.at_tp(tp).torque)

    def hz(w):
        return None if w is None else float(system.mesh_hz(w))

    def rpm(w):
        return None if w is None else float(system.pinion_rpm(w))

    for key in ("tp_star", "tp_grazing", "tp_back_grazing", "tp"):
        if key in out:
            out[f"{key}_nm"] = torque(out[key])
    for key in ("w_cusp", "w_grazing", "w_back_grazing"):
        if key in out:
            out[f"{key}_hz"] = hz(out[key])
            out[f"{key}_rpm"] = rpm(out[key])
    return out


def _series_curves(rows: list, key_star: str, key_g: str, key_b: str, axis: str) -> list:
    """The critical values as curves over the series axis (JSON ``curves``)."""
    def col(k):
        return [r.get(k) for r in rows]

    return [{"kind": "cusp", "parameter": axis, axis: col(axis), "value": col(key_star), "w": col("w_cusp"),
             "label": "jumps end (the two folds of the hysteresis loop meet)"},
            {"kind": "grazing_envelope", "parameter": axis, axis: col(axis), "value": col(key_g),
             "w": col("w_grazing"), "label": "linear at every frequency above (p_min = 1 of the contact orbit)"},
            {"kind": "back_grazing_envelope", "parameter": axis, axis: col(axis), "value": col(key_b),
             "w": col("w_back_grazing"),
             "label": "no back-side contact (double-sided impacts) above (top of p_min = -1 on the stable orbits)"}]


def _write(path: str, doc: dict, rows: list, axis: str) -> None:
    if path == "-":
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
        return
    if Path(path).suffix.lower() == ".json":
        Path(path).write_text(json.dumps(doc, indent=1) + "\n")
        return

    coords = np.array([r[axis] for r in rows], float)
    data = {}
    for key in rows[0]:
        if key in (axis, "parameter", "mode"):
            continue
        vals = [r[key] for r in rows]
        if key == "reason":
            data[key] = ((axis,), np.array([str(v) for v in vals]))
        else:
            data[key] = ((axis,), np.array([np.nan if v is None else v for v in vals], float))
    ds = xr.Dataset(data, coords={axis: coords})
    ds.attrs.update({"title": "hypoid exact boundary (cusp and grazing envelope)",
                     "meta_json": json.dumps({k: v for k, v in doc.items() if k not in ("critical_loads",
                                                                                       "critical_damping")})})
    ds.to_netcdf(path)


def cmd_boundary(args) -> int:

    out_suffix = Path(args.output).suffix.lower() if args.output != "-" else ".json"
    if out_suffix not in (".json", ".nc"):
        raise UsageError(f"--output: expected a .json or .nc file (or - for stdout), got {args.output!r}")
    check_output(args.output, out_suffix, stdout_ok=True)
    system = _units(args)
    table = table_from_args(args)
    settings = resolve_settings(steps_per_period=args.steps_per_period)
    if args.w_max <= args.w_min or args.w_min <= 0:
        raise UsageError(f"--w-min/--w-max: need 0 < w_min < w_max, got {args.w_min}, {args.w_max}")
    base = {"w_min": args.w_min, "w_max": args.w_max, "mesh": "fixed" if args.fixed_mesh else "table",
            "mesh_table": (table.describe() if table is not None else "Table 2 (Wang & Lim 2011)"),
            "units": args.units}
    if system is not None:
        base["system"] = system.to_dict()
    if args.parameter == "zeta":
        if args.load is None:
            raise UsageError("--parameter zeta needs --load TP (the load whose jumps end)")
        if args.zeta.size != 1:
            raise UsageError("--parameter zeta: --zeta is the one damping ratio the folds are seeded at")
        r = xb.critical_damping(args.load, zeta_seed=float(args.zeta[0]), fixed_mesh=args.fixed_mesh,
                                table=table, extrapolate=args.extrapolate, w_min=args.w_min, w_max=args.w_max,
                                settings=settings)
        rows = [_physical(r.to_dict(), system)]
        doc = dict(base, parameter="zeta", critical_damping=rows,
                   curves=_series_curves(rows, "zeta_star", "zeta_grazing", "zeta_back_grazing", "tp"))
        _write(args.output, doc, rows, "tp")
        z = rows[0]
        print(f"Tp {args.load:g}: jumps end at zeta* = {_fmt(z['zeta_star'])} (cusp w = {_fmt(z['w_cusp'])}); "
              f"linear at every frequency above zeta_g = {_fmt(z['zeta_grazing'])}; "
              f"back-side contact only below zeta_b = {_fmt(z['zeta_back_grazing'])}"
              + (f" [{z['reason']}]" if z["reason"] else ""), file=sys.stderr)
        return 0
    seed = 2.01 if args.load is None else args.load
    case = LoadCase.from_table(seed, zeta=float(args.zeta[np.argmin(np.abs(args.zeta - 0.04))]), table=table,
                               extrapolate=args.extrapolate)
    res = xb.critical_loads(args.zeta, case=case, tp_seed=seed, fixed_mesh=args.fixed_mesh, table=table,
                            extrapolate=args.extrapolate, w_min=args.w_min, w_max=args.w_max, settings=settings,
                            back_grazing=True)
    rows = [_physical(r.to_dict(), system) for r in res]
    doc = dict(base, parameter="tp", tp_seed=seed, critical_loads=rows,
               curves=_series_curves(rows, "tp_star", "tp_grazing", "tp_back_grazing", "zeta"))
    _write(args.output, doc, rows, "zeta")
    for z in rows:
        print(f"zeta {z['zeta']:.4g}: Tp* = {_fmt(z['tp_star'])} (cusp w = {_fmt(z['w_cusp'])}), "
              f"Tp_g = {_fmt(z['tp_grazing'])}, Tp_b = {_fmt(z['tp_back_grazing'])}"
              + (f" [{z['reason']}]" if z["reason"] else ""), file=sys.stderr)
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.5f}"


def register(sub) -> None:
    p = subcommand(sub, "boundary", cmd_boundary,
                   "exact jump/linear boundary: Tp*(zeta) at the cusp, grazing load Tp_g; "
                   "JSON or netCDF")
    p.add_argument("--zeta", type=value_grid, default=np.array([0.04]), metavar="LO:HI:N",
                   help="damping ratios (N values, ends included; default 0.04); with --parameter zeta the one "
                        "ratio the folds are seeded at")
    p.add_argument("--load", type=finite_float, metavar="TP",
                   help="with --parameter zeta: the load; else the load the folds are seeded at (default 2.01) "
                        "and, with --fixed-mesh, whose mesh is held fixed")
    p.add_argument("--parameter", choices=["tp", "zeta"], default="tp",
                   help="tp: the critical load against zeta (default); zeta: the critical damping of --load")
    p.add_argument("--fixed-mesh", action="store_true",
                   help="hold the mesh of --load fixed while Tp varies (default: the table's load-dependent mesh)")
    p.add_argument("--extrapolate", action="store_true",
                   help="follow curves outside the mesh table's load range (Table 2: 0.99..3.27)")
    add_table_option(p)
    p.add_argument("--w-min", type=finite_float, default=0.1, help="lowest frequency (default 0.1)")
    p.add_argument("--w-max", type=finite_float, default=2.5, help="highest frequency (default 2.5)")
    add_steps_option(p)
    p.add_argument("--units", choices=["dimensionless", "physical"], default="dimensionless",
                   help="physical: torques also in N·m, frequencies in mesh Hz and pinion rpm")
    p.add_argument("--system", metavar="FILE.json",
                   help="with --units physical: the gear pair in SI (default: the paper's Table 1 pair)")
    add_output_option(p, "FILE.json|FILE.nc", "output file, or - for stdout")
