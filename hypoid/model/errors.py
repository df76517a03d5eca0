"""The project's validation error: every bad input surfaces as this, naming the field."""
from __future__ import annotations


class ValidationError(ValueError):
    """A bad input value. ``field`` names it (dotted path, e.g. ``mesh.k.amplitudes[0]``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")
