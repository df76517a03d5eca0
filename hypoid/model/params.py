"""Parameter types shared by the model objects: finite, bounded numbers that fail with a
:class:`~hypoid.model.errors.ValidationError` naming the field and the allowed range."""
from __future__ import annotations

import math
import numbers

import param

from hypoid.model.errors import ValidationError


def _range_text(bounds, inclusive) -> str:
    lo, hi = bounds if bounds is not None else (None, None)
    left = "[" if inclusive[0] else "("
    right = "]" if inclusive[1] else ")"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


class _NamedBounds:
    """param's bound check, re-raised as a :class:`ValidationError` naming the field."""

    def _check_bounds_named(self, name, val):
        try:
            super()._validate(val)
        except ValueError:
            raise ValidationError(
                name, f"{val!r} is outside the allowed range {_range_text(self.bounds, self.inclusive_bounds)}"
            ) from None


class Finite(_NamedBounds, param.Number):
    """A finite number within bounds; the doc string carries the unit in brackets."""

    def _validate(self, val):
        name = self.name or "value"
        if val is None and self.allow_None:
            return
        if isinstance(val, bool) or not isinstance(val, numbers.Real):
            raise ValidationError(name, f"expected a number, got {val!r}")
        if not math.isfinite(float(val)):
            raise ValidationError(name, f"must be finite, got {val!r}")
        self._check_bounds_named(name, val)


class Count(_NamedBounds, param.Integer):
    """A bounded integer count."""

    def _validate(self, val):
        name = self.name or "value"
        if isinstance(val, bool) or not isinstance(val, numbers.Integral):
            raise ValidationError(name, f"expected an integer, got {val!r}")
        self._check_bounds_named(name, val)


def check_range(field: str, value: float, lo: float | None, hi: float | None) -> float:
    """Validate a plain float argument (not a param field)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValidationError(field, f"expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValidationError(field, f"must be finite, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ValidationError(field, f"{value!r} is outside the allowed range {_range_text((lo, hi), (True, True))}")
    return value
