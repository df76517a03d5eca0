"""Reproduction of Wang & Lim (2011): the runs behind Figures 2-5 and 7-9, and the paper's claims
(docs/model.md, "The paper's claims") checked against them.

:func:`reproduce` runs the load study (Table 2's five loads, zeta 0.04), the damping study
(zeta 0.01, 0.02, 0.04, 0.08 at Tp 2.01), locates every jump, and takes the time histories of
Figures 8 and 9 from the Tp 2.01 sweep.  :func:`evaluate_claims` turns the runs into a list of
:class:`Claim` -- what the paper says, what hypoid computes (numbers), and whether they agree
by a stated, checkable rule.  Nothing here is a stored result: every number comes from the
runs.  :func:`paper_report` writes them as one offline HTML page (:mod:`hypoid.reporting.paper_page`).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from hypoid.analysis.jumps import JumpAnalysis, find_jumps
from hypoid.model.case import LoadCase
from hypoid.numerics import solver_layout as sk
from hypoid.numerics.impact import ImpactType
from hypoid.solve.settings import SolverSettings, resolve_settings
from hypoid.solve.sweep import Simulation, SweepResult, frequency_grid, simulate, sweep

PAPER_LOADS = (0.99, 1.37, 2.01, 2.81, 3.27)
DAMPING_RATIOS = (0.01, 0.02, 0.04, 0.08)
DEFAULT_ZETA = 0.04
CLOSE_UP_LOAD = 2.01
#: Figure 3: the band (plot axis) of the mean mesh force per load.
FIGURE3_BANDS = {0.99: (1.60, 1.80), 1.37: (2.25, 2.40), 2.01: (3.40, 3.60), 2.81: (4.80, 4.95),
                 3.27: (5.60, 5.80)}
#: The bands are read off the figure's axes ("about"): 0.1 % slack.
BAND_SLACK = 1e-3
#: "Several per cent at light load with double-sided impacts": the most a mean may depart from
#: Fs, and only at double-sided points, for the light-load claim to hold.
LIGHT_LOAD_DEPARTURE = 0.10
#: "Well under 1 % while the teeth stay in contact".
CONTACT_DEPARTURE = 0.01
#: mean(L Fd) = Fs is exact for a steady periodic response; the solver reaches it to this.
IDENTITY_TOL = 1e-6
#: Figures 8 and 9: impact type per frequency, sweeping up and down at Tp 2.01, zeta 0.04.
FIGURE8_UP = {0.90: "N1", 0.95: "D", 1.00: "S1", 1.05: "S1", 1.10: "N1"}
FIGURE9_DOWN = {1.10: "N1", 1.05: "S1", 1.00: "S1", 0.95: "D", 0.90: "D", 0.85: "N1"}
#: The band of frequencies the paper calls "near the primary resonance" for Tp 2.01.
PRIMARY_BAND = (0.8, 1.2)
HISTORY_PERIODS = 5


@dataclass
class PaperCase:
    """One case of the reproduction: its sweep and its (refined) jump analysis."""

    tp: float
    zeta: float
    result: SweepResult
    jumps: JumpAnalysis


@dataclass
class Claim:
    """One checked statement of the paper."""

    ident: str
    figure: str
    claim: str
    paper: str
    computed: str
    agrees: bool
    values: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"id": self.ident, "figure": self.figure, "claim": self.claim, "paper": self.paper,
                "computed": self.computed, "agrees": bool(self.agrees), "values": self.values}


@dataclass
class Reproduction:
    """All runs of the reproduction and the claims checked on them."""

    loads: dict[float, PaperCase]
    damping: dict[float, PaperCase]
    up: dict[float, Simulation]
    down: dict[float, Simulation]
    frequencies: np.ndarray
    settings: SolverSettings
    seconds: float
    claims: list[Claim] = field(default_factory=list)

    @property
    def all_agree(self) -> bool:
        return all(c.agrees for c in self.claims)


def _study(tp: float, zeta: float, frequencies, settings) -> PaperCase:

    result = sweep(LoadCase.from_table(tp, zeta=zeta), frequencies, settings=settings)
    return PaperCase(tp, zeta, result, find_jumps(result, refine=True))


def _history(result: SweepResult, branch: str, w: float, periods: int) -> Simulation:
    """The steady orbit of a sweep point (from its recorded end state: that branch's orbit)."""
    pt = result.point(branch, w)
    return simulate(result.case, pt["frequency"], x0=(pt["end_p"], pt["end_v"]), periods=periods,
                    settings=result.settings)


def reproduce(frequencies=None, settings: SolverSettings | None = None, method: str | None = None,
              workers: int | None = None, periods: int = HISTORY_PERIODS) -> Reproduction:
    """Run both studies and the time histories; evaluate the claims.

    The eight distinct cases run in a thread pool (the kernels release the GIL; each sweep also
    runs its two branches concurrently, while the jump location is sequential per case)."""
    t0 = time.perf_counter()
    w = frequency_grid() if frequencies is None else np.asarray(frequencies, dtype=float)
    st = resolve_settings(settings, method)
    cases = [(tp, DEFAULT_ZETA) for tp in PAPER_LOADS]
    cases += [(CLOSE_UP_LOAD, z) for z in DAMPING_RATIOS if z != DEFAULT_ZETA]
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 2) as pool:
        studies = dict(zip(cases, pool.map(lambda c: _study(c[0], c[1], w, st), cases)))
    loads = {tp: studies[(tp, DEFAULT_ZETA)] for tp in PAPER_LOADS}
    damping = {z: studies[(CLOSE_UP_LOAD, z)] for z in DAMPING_RATIOS}
    close = loads[CLOSE_UP_LOAD].result
    up = {wf: _history(close, "up", wf, periods) for wf in FIGURE8_UP}
    down = {wf: _history(close, "down", wf, periods) for wf in FIGURE9_DOWN}
    rep = Reproduction(loads, damping, up, down, w, st, 0.0)
    rep.claims = evaluate_claims(rep)
    rep.seconds = time.perf_counter() - t0
    return rep


# -- claims -----------------------------------------------------------------------------------
def _arrays(result: SweepResult):
    ds = result.dataset
    w = np.broadcast_to(ds["frequency"].values, ds["fd_mean"].shape)
    return w, ds["fd_mean"].values, ds["impact"].values.astype(int), ds["status"].values.astype(int)


def _impacting(codes) -> np.ndarray:
    return np.isin(codes, [ImpactType.S1, ImpactType.S2, ImpactType.D])


def mean_claims(rep: Reproduction) -> list[Claim]:
    """Figure 3: the mean stays near Fs (per load), near-exactly while in contact; the identity."""
    out = []
    for tp, s in rep.loads.items():
        w, mean, codes, _ = _arrays(s.result)
        fs = s.result.fs
        lo, hi = FIGURE3_BANDS[tp]
        inside = (mean >= lo * (1 - BAND_SLACK)) & (mean <= hi * (1 + BAND_SLACK))
        outside_d = bool(np.all(codes[~inside] == ImpactType.D))
        dev = float(np.max(np.abs(mean - fs)) / fs)
        i = int(np.argmin(mean))
        values = {"tp": tp, "fs": fs, "band": [lo, hi], "mean_min": float(mean.min()),
                  "mean_max": float(mean.max()), "w_of_min": float(w.flat[i]),
                  "type_of_min": ImpactType(int(codes.flat[i])).name, "max_departure": dev,
                  "points_outside": int((~inside).sum()), "outside_all_double_sided": outside_d,
                  "points": int(mean.size)}
        computed = (f"mean {mean.min():.4f} … {mean.max():.4f} (Fs {fs:.4f}); lowest at ω {w.flat[i]:.2f} "
                    f"({values['type_of_min']}), {100 * dev:.1f} % below Fs")
        if inside.all():
            agrees = True
            computed += "; every point inside the band"
        else:
            # the paper's light-load statement: departures of several per cent at D impacts
            agrees = outside_d and dev <= LIGHT_LOAD_DEPARTURE
            ws = w[~inside]
            computed += (f"; {int((~inside).sum())} of {mean.size} points below the plotted axis {lo:.2f}, "
                         f"{'all' if outside_d else 'NOT all'} double-sided (ω {ws.min():.2f}–{ws.max():.2f}): "
                         f"the paper's axis would clip them")
        out.append(Claim(f"mean-band-{tp}", "3", f"Tp {tp}: mean mesh force stays near Fs",
                         f"mean within about {lo:.2f} … {hi:.2f} (Fig. 3 axis)"
                         + ("; and (docs/model.md, \"Mean force identity\") several per cent below Fs "
                            "at light load with double-sided impacts" if tp == min(PAPER_LOADS) else ""), computed, agrees, values))
    worst = {}
    for tp, s in rep.loads.items():
        _, mean, codes, _ = _arrays(s.result)
        n1 = codes == ImpactType.N1
        worst[tp] = float(np.max(np.abs(mean[n1] - s.result.fs)) / s.result.fs) if n1.any() else 0.0
    out.append(Claim("mean-contact", "2, 3", "While the teeth stay in contact the mean is within 1 % of Fs",
                     "well under 1 % while the teeth stay in contact",
                     "largest departure at no-impact (N1) points: "
                     + ", ".join(f"Tp {tp}: {100 * v:.2f} %" for tp, v in worst.items()),
                     all(v < CONTACT_DEPARTURE for v in worst.values()),
                     {"max_departure_n1": {str(k): v for k, v in worst.items()}}))
    errs, conv = {}, {}
    for tp, s in rep.loads.items():
        ds = s.result.dataset
        ok = ds["status"].values == sk.STATUS_OK
        errs[tp] = float(np.max(np.abs(ds["lfd_mean"].values[ok] - s.result.fs)) / s.result.fs)
        conv[tp] = float(ok.mean())
    out.append(Claim("mean-identity", "model", "Averaged over a steady period, mean(L·Fd) = Fs exactly",
                     "mean(Fd) departs from Fs only through the correlation of L(t) with Fd(t)",
                     "max |mean(L·Fd) − Fs| / Fs at converged points: "
                     + ", ".join(f"Tp {tp}: {e:.1e} ({100 * conv[tp]:.1f} % converged)" for tp, e in errs.items()),
                     all(e < IDENTITY_TOL for e in errs.values()),
                     {"identity_error": {str(k): v for k, v in errs.items()},
                      "converged_fraction": {str(k): v for k, v in conv.items()}}))
    var = {tp: float(np.max(np.abs(_arrays(s.result)[1] - s.result.fs)) / s.result.fs)
           for tp, s in rep.loads.items()}
    seq = list(var.values())
    out.append(Claim("mean-variation-load", "3", "As the load rises the mean's variation decreases",
                     "as the drive torque load is increased ... its variation decreases",
                     "max |mean − Fs| / Fs: " + ", ".join(f"Tp {tp}: {100 * v:.2f} %" for tp, v in var.items()),
                     all(a > b for a, b in zip(seq, seq[1:])), {"variation": {str(k): v for k, v in var.items()}}))
    return out


def _jump_list(study: PaperCase) -> str:
    return "; ".join(f"{j.branch} {j.kind} at {j.w:.4f}" for j in study.jumps.jumps) or "no jump"


def jump_claims(rep: Reproduction) -> list[Claim]:
    """Jumps per load (Figure 2)."""
    out = []
    for tp, s in rep.loads.items():
        a = s.jumps
        n = a.n_jumps
        per = {b: [(j.kind, j.w) for j in a.on_branch(b)] for b in ("up", "down")}
        if tp == 0.99:
            paper, ok = "several jump discontinuities", n >= 3
        elif tp == 1.37:
            paper = "two jumps: a softening one (lower frequency) and a hardening one (upper frequency)"
            ok = n == 2 and all([k for k, _ in sorted(v, key=lambda x: x[1])] == ["softening", "hardening"]
                                for v in per.values())
        elif tp == 2.01:
            paper, ok = "only a softening jump", n == 1 and set(a.kinds()) == {"softening"}
        else:
            paper, ok = "no jump", n == 0
        out.append(Claim(f"jumps-{tp}", "2", f"Tp {tp}: jumps", paper,
                         f"{n} (largest count of one sweep direction: up {len(per['up'])}, down "
                         f"{len(per['down'])}): {_jump_list(s)}", ok,
                         {"tp": tp, "n_jumps": n, "jumps": {b: [[k, w] for k, w in v] for b, v in per.items()}}))
    return out


def impact_claims(rep: Reproduction) -> list[Claim]:
    """Impact kinds per load (Figure 2's markers)."""
    counts, spans = {}, {}
    for tp, s in rep.loads.items():
        w, _, codes, _ = _arrays(s.result)
        counts[tp] = {t.name: int((codes == t).sum()) for t in ImpactType if t}
        hit = _impacting(codes)
        spans[tp] = (float(w[hit].min()), float(w[hit].max())) if hit.any() else None
    n_imp = {tp: c["S1"] + c["S2"] + c["D"] for tp, c in counts.items()}

    def text(tp):
        c = counts[tp]
        where = f" over ω {spans[tp][0]:.2f}–{spans[tp][1]:.2f}" if spans[tp] else ""
        return f"S1 {c['S1']}, S2 {c['S2']}, D {c['D']} impacting points of {sum(c.values())}{where}"

    rules = {
        0.99: ("rich single- and double-sided impacts at and above the primary resonance",
               counts[0.99]["D"] > 0 and counts[0.99]["S1"] + counts[0.99]["S2"] > 0
               and n_imp[0.99] == max(n_imp.values()) and spans[0.99] is not None and spans[0.99][1] > 1.1),
        1.37: ("fewer impacts (than Tp 0.99)", 0 < n_imp[1.37] < n_imp[0.99]),
        2.01: ("a few S1/D points near the primary resonance",
               0 < n_imp[2.01] < n_imp[1.37] and counts[2.01]["S2"] == 0 and spans[2.01] is not None
               and PRIMARY_BAND[0] < spans[2.01][0] and spans[2.01][1] < PRIMARY_BAND[1]),
        2.81: ("only single-sided impact", counts[2.81]["D"] == 0 and counts[2.81]["S1"] + counts[2.81]["S2"] > 0),
        3.27: ("no impact", n_imp[3.27] == 0),
    }
    return [Claim(f"impacts-{tp}", "2", f"Tp {tp}: tooth impacts", paper, text(tp), ok,
                  {"tp": tp, "counts": counts[tp], "impacting": n_imp[tp], "span": spans[tp]})
            for tp, (paper, ok) in rules.items()]


def boundary_claims(rep: Reproduction) -> list[Claim]:
    """The boundary: a jump iff max STD > Fs, for every case of both studies."""
    out = []
    studies = [(f"Tp {s.tp}, ζ {s.zeta}", s) for s in rep.loads.values()]
    studies += [(f"Tp {s.tp}, ζ {s.zeta}", s) for z, s in rep.damping.items() if z != DEFAULT_ZETA]
    for label, s in studies:
        a = s.jumps
        ok = a.criterion_jump == bool(a.jumps)
        high = [max(j.std_before, j.std_after) for j in a.jumps]
        above = sum(h > a.fs for h in high)
        extra = (f"; {above} of {len(high)} jumps have their high side above Fs"
                 + ("" if above == len(high) else
                    f" (lowest top {min(high):.3f} = {min(high) / a.fs:.2f} Fs)")) if high else ""
        out.append(Claim(f"boundary-{s.tp}-{s.zeta}", "2, 4", f"{label}: jump iff Fd STD exceeds Fs",
                         "a jump appears when the dynamic mesh force (STD) exceeds the mean; below it the "
                         "response is effectively linear",
                         f"max STD / Fs {a.max_std_over_fs:.3f} → {'jump expected' if a.criterion_jump else 'linear'}; "
                         f"{a.n_jumps} jump(s) found{extra}", ok,
                         {"tp": s.tp, "zeta": s.zeta, "max_std_over_fs": a.max_std_over_fs,
                          "criterion_jump": a.criterion_jump, "n_jumps": a.n_jumps,
                          "jumps_above_fs": above, "jumps": len(high)}))
    return out


def damping_claims(rep: Reproduction) -> list[Claim]:
    """Figures 4 and 5: more damping lowers STD, jumps and impacts; the mean level stays."""
    zs = list(rep.damping)
    std = [rep.damping[z].jumps.max_std for z in zs]
    nj = [rep.damping[z].jumps.n_jumps for z in zs]
    ni = [int(_impacting(_arrays(rep.damping[z].result)[2]).sum()) for z in zs]
    fs = rep.damping[zs[0]].result.fs
    med = [float(np.median(_arrays(rep.damping[z].result)[1])) for z in zs]
    var = [float(np.max(np.abs(_arrays(rep.damping[z].result)[1] - fs)) / fs) for z in zs]
    med_dev = max(abs(m - fs) / fs for m in med)

    def seq(xs, f):
        return ", ".join(f"ζ {z}: {f(x)}" for z, x in zip(zs, xs))

    dec = lambda xs: all(a > b for a, b in zip(xs, xs[1:]))  # noqa: E731
    noninc = lambda xs: all(a >= b for a, b in zip(xs, xs[1:])) and xs[0] > xs[-1]  # noqa: E731
    return [
        Claim("damping-std", "4", "More damping: the dynamic mesh force falls",
              "as ζ is increased, the dynamic mesh force tends to decrease",
              "max STD " + seq(std, lambda x: f"{x:.3f}"), dec(std), {"max_std": dict(zip(map(str, zs), std))}),
        Claim("damping-jumps", "4", "More damping: jumps lessen", "occurrence of jump discontinuity ... lessen",
              "jumps per sweep " + seq(nj, str), noninc(nj), {"n_jumps": dict(zip(map(str, zs), nj))}),
        Claim("damping-impacts", "4", "More damping: tooth impacts lessen", "occurrence of ... tooth impacts lessen",
              "impacting points " + seq(ni, str), noninc(ni), {"impacting": dict(zip(map(str, zs), ni))}),
        Claim("damping-mean", "4, 5", "More damping: the mean level does not change",
              "the mean value does not change at all ... changes very little",
              "median of the mean over frequency " + seq(med, lambda x: f"{x:.4f}") + f" (Fs {fs:.4f}); "
              f"largest median departure {100 * med_dev:.3f} %", med_dev < 1e-3,
              {"median_mean": dict(zip(map(str, zs), med)), "max_median_departure": med_dev}),
        Claim("damping-mean-variation", "5", "More damping: the mean's variation decreases",
              "as ζ is increased ... its variation tends to decrease",
              "max |mean − Fs| / Fs " + seq(var, lambda x: f"{100 * x:.2f} %"), dec(var),
              {"variation": dict(zip(map(str, zs), var))}),
    ]


def time_domain_claims(rep: Reproduction) -> list[Claim]:
    """Figures 8 and 9: impact type at each time-domain frequency of the Tp 2.01 sweep."""
    out = []
    result = rep.loads[CLOSE_UP_LOAD].result
    for fig, branch, expected, sims in (("8", "up", FIGURE8_UP, rep.up), ("9", "down", FIGURE9_DOWN, rep.down)):
        for w, paper in expected.items():
            pt = result.point(branch, w)
            sweep_type = pt["impact_type"].name
            history_type = sims[w].impact.name
            ok = sweep_type == history_type == paper and abs(pt["frequency"] - w) < 1e-9
            out.append(Claim(f"fig{fig}-{w:.2f}", fig, f"Sweeping {branch}, ω {w:.2f}: impact type", paper,
                             f"{sweep_type} (sweep point at ω {pt['frequency']:.2f}); time history {history_type}",
                             ok, {"branch": branch, "w": w, "sweep": sweep_type, "history": history_type}))
    return out


def evaluate_claims(rep: Reproduction) -> list[Claim]:
    return (mean_claims(rep) + jump_claims(rep) + impact_claims(rep) + boundary_claims(rep)
            + damping_claims(rep) + time_domain_claims(rep))


__all__ = ["Claim", "Reproduction", "PaperCase", "evaluate_claims", "reproduce"]
