"""Stopping long analyses that a newer request has superseded.

A computation that may take seconds to minutes (the exact boundary curves behind the dashboard's
operating map) takes ``cancelled``: a callable asked at each step of its loops (a continuation
step, a scanned frequency), True meaning the result is no longer wanted.  Inside, :func:`check`
raises :class:`Cancelled` there, which unwinds the nested loops at once; the public entry point
(e.g. :func:`hypoid.analysis.exact_boundary.boundary_curves`) catches it and returns None, as
:func:`hypoid.analysis.operating_map.compute_rows` does for the map's rows.
"""
from __future__ import annotations

from typing import Callable

Cancel = Callable[[], bool] | None


class Cancelled(Exception):
    """The computation was superseded (its ``cancelled()`` returned True)."""


def check(cancelled: Cancel) -> None:
    """Raise :class:`Cancelled` if ``cancelled`` (may be None: never) says the work is superseded."""
    if cancelled is not None and cancelled():
        raise Cancelled


__all__ = ["Cancel", "Cancelled", "check"]
