"""The dashboard's inputs as one ``param.Parameterized`` object.

Everything a view depends on — the load case, the mesh harmonics, the frequency grid and the
solver — lives here, so the URL can be synced with it (:class:`components.url.UrlState`) and a run
is keyed by :meth:`SweepParameters.key`.  Phases are kept in multiples of pi, as Table 2 of the
paper prints them; :meth:`SweepParameters.case` converts to the engine's radians.

The mesh table (``table``, default the paper's Table 2; an uploaded tooth-contact table is held
per session, here) gives the load range, eta and the harmonic defaults.  It cannot go into the
URL; it is part of the run key by its content hash (:data:`KEY_HASH_FUNCS`).
"""
from __future__ import annotations

import math

import numpy as np
import param

import hypoid
from hypoid.model.mesh import MAX_HARMONICS, QUANTITY_INFO
from hypoid.model.tables import MeshTable

QUANTITIES = ("lambda_p", "lambda_g", "k", "e")
#: The paper's symbols, for labels.
SYMBOLS = {"lambda_p": "λp", "lambda_g": "λg", "k": "k", "e": "e"}
#: Most harmonics the controls offer per quantity, two sliders each; a table with more is refused
#: with a message (the engine, through the API, accepts up to ``hypoid.model.mesh.MAX_HARMONICS``).
MAX_UI_HARMONICS = 8
DEFAULT_TP = 2.01
DEFAULT_ZETA = 0.04
#: What a harmonic list holds: numbers only, so a list of anything else from a URL is refused when
#: set (with a message) instead of failing later, when the run key is built.
NUMBER = (int, float)


def amp_name(q: str) -> str:
    return f"{q}_a"


def phase_name(q: str) -> str:
    return f"{q}_phi"


HARMONIC_PARAMS = tuple(n for q in QUANTITIES for n in (amp_name(q), phase_name(q)))


#: ``pn.cache`` hash functions for what a run key holds besides plain values: a mesh table hashes
#: by its content (the default would hash ``id()``, which a later table may reuse).
KEY_HASH_FUNCS = {MeshTable: lambda table: table.digest.encode()}


def _tidy(x: float) -> float:
    # 15 significant digits: drops the float noise of the x pi round trip (0.5700000000000001)
    # while keeping what any table gives (the old 6 decimals zeroed small amplitudes)
    return float(f"{float(x):.15g}")


def table_defaults(tp: float, table: MeshTable | None = None) -> dict[str, list[float]]:
    """Harmonic amplitudes and phases (x pi) of the mesh table (default Table 2) at load ``tp``
    (PCHIP between rows)."""
    mesh = (table or hypoid.default_table()).mesh_at(tp)
    out = {}
    for q in QUANTITIES:
        s = getattr(mesh, q)
        out[amp_name(q)] = [_tidy(a) for a in s.amplitudes]
        out[phase_name(q)] = [_tidy(p / math.pi) for p in s.phases]
    return out


def check_table(table: MeshTable) -> None:
    """ValidationError for a table the dashboard cannot offer (the API takes it): a single load
    (nothing for the load slider to span) or more harmonics than the controls show."""
    if len(table.tp) < 2:
        raise hypoid.ValidationError(table.source, "the dashboard needs at least two loads (rows) to span the "
                                                   "load slider; a single-load table works through the API")
    for q in QUANTITIES:
        if table.nharm[q] > MAX_UI_HARMONICS:
            raise hypoid.ValidationError(
                f"{table.source}: column '{q}_a{table.nharm[q]}'",
                f"the dashboard offers at most {MAX_UI_HARMONICS} harmonics per quantity, this table has "
                f"{table.nharm[q]} of {q}; the Python API (hypoid.MeshTable) takes up to {MAX_HARMONICS}")


class SweepParameters(param.Parameterized):
    """Inputs of one sweep. Changing ``tp`` alone reloads the mesh defaults of that load; changing
    ``tp`` together with harmonics (a shared URL) keeps the given harmonics.  :meth:`use_table`
    switches the mesh table; ``tp``'s bounds follow it (on this instance only)."""

    table = param.ClassSelector(class_=MeshTable, default=hypoid.default_table(), instantiate=False,
                                doc="Mesh table: load range, eta and harmonic defaults (Table 2 unless uploaded)")
    tp = param.Number(DEFAULT_TP, bounds=(0.99, 3.27), label="Load Tp (–)",
                      doc="Dimensionless pinion torque; mesh parameters interpolated from the table")
    zeta = param.Number(DEFAULT_ZETA, bounds=(0.005, 0.3), label="Damping ratio ζ (–)")
    lambda_p_a = param.List([0.010], item_type=NUMBER, doc="λp harmonic amplitudes (–)")
    lambda_p_phi = param.List([0.22], item_type=NUMBER, doc="λp harmonic phases (× π rad)")
    lambda_g_a = param.List([0.009], item_type=NUMBER, doc="λg harmonic amplitudes (–)")
    lambda_g_phi = param.List([0.22], item_type=NUMBER, doc="λg harmonic phases (× π rad)")
    k_a = param.List([0.053], item_type=NUMBER, doc="k harmonic amplitudes (–)")
    k_phi = param.List([-0.57], item_type=NUMBER, doc="k harmonic phases (× π rad)")
    e_a = param.List([0.49], item_type=NUMBER, doc="e harmonic amplitudes (half backlash b)")
    e_phi = param.List([0.74], item_type=NUMBER, doc="e harmonic phases (× π rad)")
    w_min = param.Number(0.1, bounds=(0.05, 4.0), label="ω/ωn from (–)")
    w_max = param.Number(2.5, bounds=(0.05, 4.0), label="ω/ωn to (–)")
    w_step = param.Number(0.01, bounds=(0.001, 1.0), label="Resolution Δω/ωn (–)")
    method = param.Selector(default="rk4", objects=["rk4", "dopri5"], label="Integrator")

    def __init__(self, **params):
        explicit = set(params) & set(HARMONIC_PARAMS)
        table = params.pop("table", None)
        tp = params.pop("tp", None) if table is not None else None  # checked against the table's range
        super().__init__(**params)
        if table is not None:
            self.use_table(table, tp=tp, keep_harmonics=bool(explicit))
        elif not explicit:  # the class defaults are Table 2 at Tp 2.01; follow a different tp
            self.param.update(**table_defaults(self.tp, self.table))
        # registered first, so it runs before any view's watcher on the same change
        self.param.watch(self._follow_load, ["tp", "table", *HARMONIC_PARAMS])

    def _follow_load(self, *events):
        names = {e.name for e in events}
        if "tp" in names and not names & {"table", *HARMONIC_PARAMS}:  # use_table sets its own
            self.reset_mesh()

    def reset_mesh(self) -> None:
        """Mesh harmonics back to the (interpolated) table values at the current load."""
        self.param.update(**table_defaults(self.tp, self.table))

    def use_table(self, table: MeshTable | None, tp: float | None = None, keep_harmonics: bool = False) -> None:
        """Make ``table`` (None: Table 2) the mesh table: ``tp``'s bounds become its load range,
        the load is ``tp`` if given, else the current one if inside (else the nearest end), and
        the harmonics are the table's there, all in one update (one run).  ValidationError
        (nothing changed) for a table the dashboard cannot offer (:func:`check_table`) or a
        given ``tp`` outside its range."""
        table = hypoid.default_table() if table is None else table
        check_table(table)
        lo, hi = table.tp_range
        if tp is not None and not lo <= tp <= hi:
            raise hypoid.ValidationError("tp", f"{tp} is outside the table's load range [{lo:g}, {hi:g}]")
        tp = min(max(float(self.tp), lo), hi) if tp is None else float(tp)
        try:  # the engine's checks at this load, before anything changes (rows are checked on reading)
            hypoid.LoadCase.from_table(tp, zeta=self.zeta, table=table).to_array()
        except hypoid.ValidationError as err:
            raise hypoid.ValidationError(f"{table.source}: at Tp {tp:g}", str(err)) from None
        old = self.param.tp.bounds
        # widen to both ranges while the value moves, so no moment has tp outside its bounds
        self.param.tp.bounds = (min(old[0], lo), max(old[1], hi))
        harmonics = {} if keep_harmonics else table_defaults(tp, table)
        self.param.update(table=table, tp=tp, **harmonics)
        self.param.tp.bounds = (lo, hi)

    def harmonics(self, q: str) -> tuple[list[float], list[float]]:
        return list(getattr(self, amp_name(q))), list(getattr(self, phase_name(q)))

    def set_harmonic(self, q: str, n: int, amplitude: float | None = None, phase: float | None = None) -> None:
        """Set harmonic ``n`` (0-based) of quantity ``q``; ``phase`` in multiples of pi."""
        amps, phs = self.harmonics(q)
        if amplitude is not None:
            amps[n] = float(amplitude)
        if phase is not None:
            phs[n] = float(phase)
        self.param.update(**{amp_name(q): amps, phase_name(q): phs})

    def add_harmonic(self, q: str) -> None:
        amps, phs = self.harmonics(q)
        if len(amps) < MAX_UI_HARMONICS:
            self.param.update(**{amp_name(q): amps + [0.0], phase_name(q): phs + [0.0]})

    def remove_harmonic(self, q: str) -> None:
        amps, phs = self.harmonics(q)
        if len(amps) > 1:
            self.param.update(**{amp_name(q): amps[:-1], phase_name(q): phs[:-1]})

    # -- what the engine takes ---------------------------------------------------------------
    def key(self) -> tuple:
        """Hashable identity of a run: equal keys give identical sweeps (the cache key).

        ``(tp, zeta, harmonics, w_min, w_max, w_step, method, table)``; the table compares and
        hashes by content, so two tables never share a cached sweep."""
        harm = tuple(tuple(float(x) for x in getattr(self, n)) for n in HARMONIC_PARAMS)
        return (float(self.tp), float(self.zeta), harm, float(self.w_min), float(self.w_max),
                float(self.w_step), self.method, self.table)

    def case(self) -> hypoid.LoadCase:
        """The load case: the table at ``tp`` (eta from the table) with these harmonics.

        Raises :class:`hypoid.ValidationError` for values the engine rejects."""
        return case_from_key(self.key())

    def frequencies(self) -> np.ndarray:
        return hypoid.frequency_grid(self.w_min, self.w_max, self.w_step)

    def amplitude_bounds(self, q: str) -> tuple[float, float]:
        return QUANTITY_INFO[q][1]


def table_of(key: tuple) -> MeshTable:
    """The mesh table of a :meth:`SweepParameters.key` (a key of only the first seven items: Table 2)."""
    return key[7] if len(key) > 7 else hypoid.default_table()


def case_from_key(key: tuple) -> hypoid.LoadCase:
    """Build the :class:`hypoid.LoadCase` a :meth:`SweepParameters.key` describes."""
    tp, zeta, harm = key[0], key[1], key[2]
    base = hypoid.LoadCase.from_table(tp, zeta=zeta, table=table_of(key))
    over = {}
    for i, q in enumerate(QUANTITIES):
        amps, phs = harm[2 * i], harm[2 * i + 1]
        if len(amps) != len(phs):
            raise hypoid.ValidationError(f"{q}.phases", f"expected {len(amps)} phases, got {len(phs)}")
        over[q] = (list(amps), [p * math.pi for p in phs])
    return base.copy(**over)


class PointSelection(param.Parameterized):
    """The sweep point the inspector shows: a branch and a frequency (snapped to the grid)."""

    branch = param.Selector(default="up", objects=["up", "down"], label="Branch")
    w = param.Number(default=0.95, bounds=(0.05, 4.0), label="ω/ωn (–)")
