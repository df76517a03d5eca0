"""The time-varying mesh: its four harmonic series (radii, stiffness, transmission error).

All quantities are dimensionless as in Wang & Lim (2011), eq. (8): displacement in half-backlash
units b, time in 1/omega_n, frequency in omega_n, stiffness in k_mm, radii in their means.
"""
from __future__ import annotations

import math
import numbers

import numpy as np
import param

from hypoid.model import layout as eq
from hypoid.model.errors import ValidationError
from hypoid.model.params import Finite

#: Per quantity: (label, allowed amplitude range, note).  Radii and stiffness must stay positive,
#: so their amplitudes are bounded and their sum must be < 1.
QUANTITY_INFO = {
    "lambda_p": ("pinion directional rotation radius λp / λpm", (0.0, 0.5), "[–]"),
    "lambda_g": ("gear directional rotation radius λg / λgm", (0.0, 0.5), "[–]"),
    "k": ("mesh stiffness k / kmm", (0.0, 0.95), "[–]"),
    "e": ("unloaded transmission error e / b", (0.0, 50.0), "[half backlash b]"),
}
MAX_HARMONICS = 32
PHASE_LIMIT = 100.0  # radians; any phase is allowed, absurd ones are typos


class FloatList(param.List):
    """A list of finite floats, each within ``item_bounds``, or within the bounds its owner holds
    in the attribute ``owner_bounds`` names (one range per instance without a per-instance copy
    of the parameter, which param makes at ~0.5 ms each)."""

    __slots__ = ["item_bounds", "owner_bounds"]

    def __init__(self, default=None, *, item_bounds=(None, None), owner_bounds=None, **kwargs):
        self.item_bounds = item_bounds
        self.owner_bounds = owner_bounds
        super().__init__(default=default if default is not None else [], **kwargs)

    def __set__(self, obj, val):
        bounds = getattr(obj, self.owner_bounds, None) if obj is not None and self.owner_bounds else None
        if bounds is not None:
            self.check_items(val, bounds)
        super().__set__(obj, val)

    def _validate(self, val):
        self.check_items(val, self.item_bounds)

    def check_items(self, val, bounds) -> None:
        name = self.name or "value"
        if not isinstance(val, (list, tuple, np.ndarray)):
            raise ValidationError(name, f"expected a list of numbers, got {val!r}")
        if len(val) > MAX_HARMONICS:
            raise ValidationError(name, f"at most {MAX_HARMONICS} harmonics are supported, got {len(val)}")
        lo, hi = bounds
        for i, x in enumerate(val):
            if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(float(x)):
                raise ValidationError(f"{name}[{i}]", f"must be a finite number, got {x!r}")
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                raise ValidationError(f"{name}[{i}]", f"{x!r} is outside the allowed range [{lo}, {hi}]")


def _floats(values) -> list:
    return [float(a) if isinstance(a, numbers.Real) and not isinstance(a, bool) else a for a in values]


class HarmonicSeries(param.Parameterized):
    """A periodic mesh quantity: ``mean + sum_n a_n cos(n w t + phi_n)``.

    ``mean`` is 1 for the radii and the stiffness (they are scaled by their means) and 0 for the
    transmission error.  ``n`` runs from 1; Table 2 of the paper is the one-harmonic case.
    """

    quantity = param.Selector(default="k", objects=list(QUANTITY_INFO), constant=True,
                              doc="Which mesh quantity this series describes.")
    amplitudes = FloatList(default=[0.0], owner_bounds="_bounds",
                           doc="Harmonic amplitudes a_n, n = 1, 2, … [same unit as the quantity]")
    phases = FloatList(default=[0.0], item_bounds=(-PHASE_LIMIT, PHASE_LIMIT),
                       doc="Harmonic phases phi_n [rad]")

    def __init__(self, quantity="k", amplitudes=(0.0,), phases=None, **params):
        amplitudes = _floats(amplitudes)
        phases = [0.0] * len(amplitudes) if phases is None else _floats(phases)
        if quantity not in QUANTITY_INFO:
            raise ValidationError("quantity", f"unknown mesh quantity {quantity!r}; expected one of {list(QUANTITY_INFO)}")
        self._check_pair(quantity, amplitudes, phases)  # before any value is set: a bad pair sets nothing
        super().__init__(quantity=quantity, name=quantity, amplitudes=amplitudes, phases=phases, **params)
        #: this quantity's amplitude range, which every later assignment is checked against
        self._bounds = QUANTITY_INFO[quantity][1]

    @classmethod
    def _check_pair(cls, quantity: str, amps, phs) -> None:
        try:
            cls.param.amplitudes.check_items(amps, QUANTITY_INFO[quantity][1])
            cls.param.phases._validate(phs)
        except ValidationError as err:
            raise ValidationError(f"{quantity}.{err.field}", str(err).split(": ", 1)[1]) from None
        if len(amps) != len(phs):
            raise ValidationError(f"{quantity}.phases", f"expected {len(amps)} phases (one per amplitude), got {len(phs)}")
        if quantity != "e" and sum(amps) >= 1.0:
            raise ValidationError(f"{quantity}.amplitudes",
                                  f"amplitudes sum to {sum(amps):.4g}; must stay below 1 so {quantity} stays positive")

    def set(self, amplitudes=None, phases=None):
        """Set amplitudes and phases together (validated as a pair)."""
        amps = list(self.amplitudes if amplitudes is None else amplitudes)
        phs = list(self.phases if phases is None else phases)
        self._check_pair(self.quantity, amps, phs)
        with param.parameterized.discard_events(self):
            self.param.update(amplitudes=amps, phases=phs)
        self.param.trigger("amplitudes", "phases")

    def check(self):
        """Cross-field checks of the current values: one phase per amplitude; radii and stiffness stay positive."""
        self._check_pair(self.quantity, self.amplitudes, self.phases)

    @property
    def nharm(self) -> int:
        return len(self.amplitudes)

    @property
    def mean(self) -> float:
        return 0.0 if self.quantity == "e" else 1.0

    def __call__(self, t, w):
        """Evaluate the series at times ``t`` for mesh frequency ``w`` (numpy, for plots)."""
        t = np.asarray(t, dtype=float)
        out = np.full_like(t, self.mean)
        for n, (a, ph) in enumerate(zip(self.amplitudes, self.phases), start=1):
            out += a * np.cos(n * w * t + ph)
        return out

    def to_dict(self) -> dict:
        return {"amplitudes": list(map(float, self.amplitudes)), "phases": list(map(float, self.phases))}

    def __repr__(self):
        return f"HarmonicSeries({self.quantity!r}, amplitudes={self.amplitudes}, phases={self.phases})"


class MeshParameters(param.Parameterized):
    """The time-varying mesh: ratio eta and the four harmonic series of Wang & Lim's eq. (9)."""

    eta = Finite(0.74, bounds=(0.0, 100.0), inclusive_bounds=(False, True), label="η",
                 doc="Inertia-radius ratio η = λgm² Ip / (λpm² Ig) [–]")
    lambda_p = param.ClassSelector(class_=HarmonicSeries, doc="Pinion directional rotation radius λp(t) [–]")
    lambda_g = param.ClassSelector(class_=HarmonicSeries, doc="Gear directional rotation radius λg(t) [–]")
    k = param.ClassSelector(class_=HarmonicSeries, doc="Mesh stiffness k(t) [–]")
    e = param.ClassSelector(class_=HarmonicSeries, doc="Unloaded transmission error e(t) [half backlash b]")

    def __init__(self, **params):
        for q in eq.QUANTITIES:
            v = params.get(q)
            if v is None:
                params[q] = HarmonicSeries(q, [0.0])
            elif isinstance(v, dict):
                params[q] = HarmonicSeries(q, v.get("amplitudes", [0.0]), v.get("phases"))
            elif not isinstance(v, HarmonicSeries):
                raise ValidationError(q, f"expected a HarmonicSeries or a dict, got {type(v).__name__}")
        super().__init__(**params)

    @property
    def series(self) -> dict[str, HarmonicSeries]:
        return {q: getattr(self, q) for q in eq.QUANTITIES}

    @property
    def nharm(self) -> int:
        return max(s.nharm for s in self.series.values())

    def to_dict(self) -> dict:
        return {"eta": float(self.eta), **{q: s.to_dict() for q, s in self.series.items()}}
