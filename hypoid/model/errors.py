"""The project's validation error: every bad input surfaces as this, naming the field."""
from __future__ import annotations

import numpy as np


class ValidationError(ValueError):
    """A bad input value. ``field`` names it (dotted path, e.g. ``mesh.k.amplitudes[0]``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def finite_values(values, field: str, *, distinct: bool = False) -> np.ndarray:
    """``values`` as a flat float array, or a :class:`ValidationError` naming ``field``: a list of
    numbers, not empty, all finite (and pairwise distinct when ``distinct``)."""
    if isinstance(values, (str, bytes, dict)):
        raise ValidationError(field, "expected a list of numbers")
    try:
        a = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValidationError(field, "expected a list of numbers") from None
    if a.size == 0:
        raise ValidationError(field, "empty list")
    if not np.all(np.isfinite(a)):
        raise ValidationError(field, "all values must be finite")
    if distinct and np.unique(a).size != a.size:
        raise ValidationError(field, "values must be distinct")
    return a
