"""Text that every storage backend can hold and every reader can print.

PostgreSQL refuses NUL in text; a name with control characters prints as garbage in logs,
tables and the dashboard. The spec's free-text fields use these types, and the HTTP boundary
refuses the same characters in paths and query strings (``server/api/text_guard.py``).
"""

from __future__ import annotations

import unicodedata
from typing import Annotated

from pydantic import AfterValidator

#: Characters allowed in multi-line text although they are control characters.
_TEXT_WHITESPACE = frozenset("\t\n\r")


def first_unstorable(value: str, allow_whitespace: bool = False) -> tuple[int, str] | None:
    """(position, character) of the first control or unencodable character, or None."""
    for position, char in enumerate(value):
        if allow_whitespace and char in _TEXT_WHITESPACE:
            continue
        category = unicodedata.category(char)
        if category == "Cc" or category == "Cs":  # control characters, lone surrogates
            return position, char
    return None


def describe_unstorable(found: tuple[int, str]) -> str:
    position, char = found
    return f"holds the control character U+{ord(char):04X} at position {position}"


def _line(value: str) -> str:
    found = first_unstorable(value)
    if found is not None:
        raise ValueError(f"{describe_unstorable(found)}; use printable characters on one line")
    return value


def _text(value: str) -> str:
    found = first_unstorable(value, allow_whitespace=True)
    if found is not None:
        raise ValueError(f"{describe_unstorable(found)}; use printable characters")
    return value


Line = Annotated[str, AfterValidator(_line)]
"""One line of printable text (a name): no control characters at all."""

Text = Annotated[str, AfterValidator(_text)]
"""Printable text that may span lines (tabs and line breaks allowed, nothing else below U+0020)."""
