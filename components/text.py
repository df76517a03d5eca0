"""User-derived text shown as text: one escape for every Markdown or Alert pane.

Panel's Markdown and Alert panes render their string with markdown-it (``gfm-like``: raw HTML
passes through), so a URL value, an uploaded file's name or cell, or an error message that
echoes what was typed could put ``<img onerror=…>`` into the page.  Everything that did not
come from this code goes through :func:`markdown_literal`; :func:`literal` binds a plain-text
parameter (an ``error`` or ``status``) to a pane that way.
"""
from __future__ import annotations

import re

import panel as pn

#: Every ASCII punctuation character: CommonMark lets each be backslash-escaped, and an escaped
#: one is always literal (no tag, entity, emphasis, link, table cell, heading or list marker).
_PUNCTUATION = re.compile(r"([!-/:-@\[-`{-~])")
#: A line break or indentation could start a new block (an indented code block shows the
#: backslashes); user text is inline, so any run of whitespace becomes one space.
_WHITESPACE = re.compile(r"\s+")
#: Longest user value quoted in a message (a 10 kB URL parameter would bury the message).
QUOTE_CHARS = 80


def markdown_literal(text) -> str:
    """``text`` (any object: ``str()`` of it) as Markdown that renders exactly that text."""
    return _PUNCTUATION.sub(r"\\\1", _WHITESPACE.sub(" ", str(text)))


def quoted(value, limit: int = QUOTE_CHARS) -> str:
    """``repr`` of a user value, cut to ``limit`` characters (with …): for messages about it."""
    r = repr(value)
    return r if len(r) <= limit else r[:limit - 1] + "…"


def literal(parameter):
    """A pane's ``object`` that follows ``parameter`` (plain text), escaped: ``Alert(literal(p))``."""
    return pn.bind(markdown_literal, parameter)
