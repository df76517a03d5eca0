"""Latest request wins: the rule every background computation of a dashboard session follows.

A session's sweeps, branch overlays (and any later view that computes in Panel's thread pool)
take a ticket per request.  A result is applied only while its ticket is the latest and the
session's document still lives: a newer request, a switched-off toggle or a closed tab each make
the work in flight outdated, and outdated work is dropped (or abandoned at its next progress
report) instead of drawing into a page that moved on.
"""
from __future__ import annotations

import itertools
import threading
from contextlib import contextmanager
from typing import Callable

import panel as pn

import hypoid

from .lifecycle import session_document, session_ended


class Abandoned(Exception):
    """Raised from a progress report of outdated work (a newer request exists) to stop it there."""


def page_outcome(compute: Callable[[], object], subject: str, work: str,
                 escape: Callable[[str], str] = str) -> tuple[object, str]:
    """``(compute(), "")``, or ``(None, message)`` for the page when it fails: bad input names
    ``subject`` ("No basins for this input — ..."), anything else names ``work`` ("The basin
    computation failed: ..."), never a traceback.  ``escape`` prepares the error's text for the
    pane it goes to; :class:`Abandoned` propagates (outdated work shows nothing)."""
    try:
        return compute(), ""
    except Abandoned:
        raise
    except hypoid.ValidationError as err:
        return None, f"No {subject} for this input — {escape(str(err))}"
    except Exception as err:  # shown in the page, never as a traceback
        return None, f"The {work} failed: {escape(f'{type(err).__name__}: {err}')}"


class LatestWins:
    """Tickets of one session's requests of one kind.

    ``session_of``: another :class:`LatestWins` whose session document this one follows (a
    computation started from a pool thread cannot see the session itself).
    """

    def __init__(self, session_of: "LatestWins | None" = None):
        self._tickets = itertools.count(1)
        self._latest = 0
        self._session_of = session_of
        self._doc = None
        #: Held while a result is applied, so that a request cannot slip in between the check and
        #: the update.
        self.lock = threading.Lock()

    @property
    def doc(self):
        """The server session's document the results are shown in (None: no server session)."""
        return self._session_of.doc if self._session_of is not None else self._doc

    @property
    def latest(self) -> int:
        return self._latest

    def issue(self) -> int:
        """A ticket for a new request; every earlier one is outdated from now on."""
        with self.lock:
            self._latest = next(self._tickets)
            self._doc = session_document() or self._doc
            return self._latest

    def current(self, ticket: int) -> bool:
        """``ticket`` is the latest request's and its session is alive."""
        return ticket == self._latest and not session_ended(self.doc)

    @contextmanager
    def applying(self, ticket: int):
        """Apply under the lock; yields whether ``ticket``'s result may be applied."""
        with self.lock:
            yield self.current(ticket)

    def close(self) -> None:
        """No ticket is current any more (the session was destroyed)."""
        with self.lock:
            self._latest = -1

    @staticmethod
    def threaded(threaded: bool | None = None) -> bool:
        """Whether :meth:`start` runs a job in Panel's thread pool: in a server session with
        threads, unless ``threaded`` says otherwise."""
        if threaded is None:
            return bool(pn.config.nthreads) and session_document() is not None
        return threaded

    @classmethod
    def start(cls, job: Callable[[], None], threaded: bool | None = None) -> None:
        """Run ``job`` in Panel's thread pool in a server session with threads, else inline (a
        notebook, a test): ``threaded`` overrides the choice."""
        if cls.threaded(threaded):
            pn.state.execute(job, schedule="thread")
        else:
            job()
