"""A case's margins to the exact curves (the verdict sentence), and the STD > Fs rule against them."""
from __future__ import annotations

import functools
import json
import math

import numpy as np
import pandas as pd

from hypoid.analysis.exact_boundary.critical import critical_load, critical_loads
from hypoid.analysis.exact_boundary.parameter import mesh_matches_table
from hypoid.model.case import LoadCase
from hypoid.model.tables import default_table


#: Tp*(zeta), Tp_g(zeta) and Tp_b(zeta) of the paper's Table 2 (load-dependent mesh, w = 0.1..2.5), computed
#: by ``hypoid boundary --zeta 0.01:0.15:71`` and shipped so the dashboard answers instantly.
SHIPPED_SERIES = "data/exact_boundary_table2.json"


@functools.lru_cache(maxsize=1)  # read once: the dashboard's verdict asks at every slider step
def shipped_series() -> dict | None:
    """The shipped Table 2 series as arrays ``zeta``, ``tp_star``, ``w_cusp``, ``tp_grazing``,
    ``w_grazing``, ``tp_back_grazing``, ``w_back_grazing`` (None if the file is missing; NaN where
    a value is outside the table's load range or was not computed).  The arrays are read-only
    (one copy serves every caller)."""
    from importlib import resources

    try:
        doc = json.loads(resources.files("hypoid").joinpath(SHIPPED_SERIES).read_text())
    except (FileNotFoundError, OSError):
        return None
    rows = doc["critical_loads"]
    out = {k: np.array([np.nan if r.get(k) is None else r[k] for r in rows], float)
           for k in ("zeta", "tp_star", "w_cusp", "tp_grazing", "w_grazing", "tp_back_grazing", "w_back_grazing")}
    for a in out.values():
        a.setflags(write=False)
    return out


def interp_series(series: dict, zeta: float, key: str) -> float:
    z = series["zeta"]
    y = series[key]
    ok = np.isfinite(y)
    if not (z[0] - 1e-12 <= zeta <= z[-1] + 1e-12):
        return math.nan
    # inside a stretch of finite values only (NaN marks: out of the table's range there)
    i = int(np.searchsorted(z, zeta))
    lo, hi = max(i - 1, 0), min(i, z.size - 1)
    if not (ok[lo] and ok[hi]):
        return math.nan
    return float(_pchip(z[ok].tobytes(), y[ok].tobytes())(zeta))


@functools.lru_cache(maxsize=64)  # keyed by the values: a series interpolated again reuses its spline
def _pchip(z: bytes, y: bytes):
    from scipy.interpolate import PchipInterpolator

    return PchipInterpolator(np.frombuffer(z), np.frombuffer(y))


def exact_margins(case: LoadCase, *, compute: bool = False, w_min: float = 0.1, w_max: float = 2.5,
                  settings=None) -> dict | None:
    """Tp*, Tp_g and Tp_b at the case's zeta and where the case's load sits between them.

    For a case of the paper's Table 2 the shipped series is interpolated in zeta (PCHIP on a
    0.002 grid: well below 1e-4 in Tp); otherwise, with ``compute``, :func:`critical_load` runs
    (seconds).  Returns None when neither applies.  ``text`` is the verdict sentence.
    """

    series = shipped_series() if mesh_matches_table(case, default_table()) else None
    star = wc = tg = wg = tb = wb = math.nan
    if series is not None and (w_min, w_max) == (0.1, 2.5):
        star, wc = interp_series(series, case.zeta, "tp_star"), interp_series(series, case.zeta, "w_cusp")
        tg, wg = interp_series(series, case.zeta, "tp_grazing"), interp_series(series, case.zeta, "w_grazing")
        tb = interp_series(series, case.zeta, "tp_back_grazing")
        wb = interp_series(series, case.zeta, "w_back_grazing")
        source = "shipped Table 2 series"
    elif compute:
        fixed = not mesh_matches_table(case, default_table())
        r = critical_load(case.zeta, case=case, tp_seed=case.tp, fixed_mesh=fixed, w_min=w_min, w_max=w_max,
                          settings=settings, back_grazing=True)
        star, wc, tg, wg = r.tp_star, r.w_cusp, r.tp_grazing, r.w_grazing
        tb, wb = r.tp_back_grazing, r.w_back_grazing
        source = "computed"
    else:
        return None
    return {"tp": float(case.tp), "zeta": float(case.zeta), "tp_star": star, "w_cusp": wc, "tp_grazing": tg,
            "w_grazing": wg, "tp_back_grazing": tb, "w_back_grazing": wb, "source": source,
            "text": margin_text(case.tp, star, tg, wc, wg, back=tb, w_back=wb)}


def margin_text(tp: float, star: float, graze: float, w_cusp: float = math.nan, w_graze: float = math.nan,
                frequency=None, *, back: float = math.nan, w_back: float = math.nan) -> str:
    """"linear at every frequency above Tp_g = …; jumps end at Tp* = …; this load is …% below it;
    no back-side contact (rattle on both flanks) above Tp_b = …" (the last part where Tp_b, the
    top of the back-side grazing curve, is known)."""
    f = frequency or (lambda w: f"ω/ωn {w:.4f}")
    parts = []
    if math.isfinite(graze):
        parts.append(f"linear at every frequency above Tp_g = {graze:.4f} (grazing at {f(w_graze)})")
    else:
        parts.append("grazing load outside the table's load range")
    if math.isfinite(star):
        parts.append(f"jumps end at Tp* = {star:.4f} (cusp at {f(w_cusp)})")
        pct = 100.0 * (star - tp) / star
        if pct > 0:
            parts.append(f"this load is {pct:.1f} % below it: it jumps")
        elif math.isfinite(graze) and tp >= graze:
            parts.append(f"this load is {-pct:.1f} % above it and above Tp_g: linear response")
        else:
            parts.append(f"this load is {-pct:.1f} % above it: no jump, impacts possible below Tp_g")
    else:
        parts.append("Tp* outside the table's load range")
    if math.isfinite(back):
        # below Tp_b the stable orbit near that frequency reaches p = -1: double-sided impacts (D)
        side = ("this load is below it: the teeth rattle on both flanks near that frequency" if tp < back
                else "this load is above it: impacts on the drive flank only")
        parts.append(f"no back-side contact (rattle on both flanks) above Tp_b = {back:.4f} "
                     f"(touching at {f(w_back)}); {side}")
    return "; ".join(parts)


def compare_criterion(boundary, critical=None):
    """The STD > Fs rule against the exact curves over the cells of a boundary map.

    ``boundary``: a :func:`hypoid.analysis.boundary_map.boundary_map` dataset (table mesh, w = 0.1..2.5).
    ``critical``: ``{zeta: CriticalLoad}`` (default: :func:`critical_loads` at the map's zetas).
    Returns a pandas DataFrame, one row per cell: the sweep's jumps, max STD / Fs, the rule's
    verdict, the exact one (jumps iff Tp < Tp*; linear iff Tp >= Tp_g), the margins
    ``tp - tp_star`` and ``tp - tp_grazing``, and ``rule`` = ``agrees``, ``false jump`` (rule says
    jump, none exists) or ``missed jump`` (a jump exists, the rule says linear).
    """

    zetas = [float(z) for z in boundary["zeta"].values]
    if critical is None:
        critical = {r.zeta: r for r in critical_loads(zetas)}
    rows = []
    for i, tp in enumerate(boundary["tp"].values):
        for k, z in enumerate(zetas):
            r = critical[z] if z in critical else min(critical.values(), key=lambda c: abs(c.zeta - z))
            ratio = float(boundary["max_std_over_fs"].values[i, k])
            rule = ratio > 1.0
            # a NaN with "left_table_range" / "above_range": the curve lies above the table's loads
            exact = bool(tp < r.tp_star) if math.isfinite(r.tp_star) else (
                True if "left_table_range" in r.reason else None)
            linear = bool(tp >= r.tp_grazing) if math.isfinite(r.tp_grazing) else (
                False if "above_range" in r.reason else None)
            rows.append({"tp": float(tp), "zeta": z, "n_jumps": int(boundary["n_jumps"].values[i, k]),
                         "max_std_over_fs": ratio, "rule_jump": rule, "exact_jump": exact,
                         "exact_linear": linear,
                         "tp_star": r.tp_star, "tp_grazing": r.tp_grazing,
                         "margin_star": float(tp - r.tp_star), "margin_grazing": float(tp - r.tp_grazing),
                         "rule": ("n/a" if exact is None else "agrees" if rule == exact
                                  else "false jump" if rule else "missed jump")})
    return pd.DataFrame(rows)
