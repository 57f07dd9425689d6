"""What every model of the spec shares: text that any storage backend can hold and any
reader can print, and numbers that are numbers.

PostgreSQL refuses NUL in text; a name with control characters prints as garbage in logs,
tables and the dashboard. The spec's free-text fields use :data:`Line` and :data:`Text`, and the
HTTP boundary refuses the same characters in paths and query strings
(``server/api/text_guard.py``). Pydantic's lax mode reads JSON ``true`` as the number 1; the
spec has no boolean field, so :class:`SpecModel` refuses booleans wherever a number goes.
"""

from __future__ import annotations

import unicodedata
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, field_validator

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


class SpecModel(BaseModel):
    """Base of the spec's models: ``true``/``false`` is refused where a number is expected."""

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans(cls, value: Any) -> Any:
        where = _boolean_in(value, "")
        if where is not None:
            raise ValueError(f"{where or 'the value'} is true/false, not a number; write a number")
        return value


def _boolean_in(value: Any, where: str) -> str | None:
    # Lists (tuples of numbers) are searched here; mappings are nested models, which check
    # their own fields and so name them more precisely.
    if isinstance(value, bool):
        return where
    if isinstance(value, list | tuple):
        for index, item in enumerate(value):
            found = _boolean_in(item, f"{where}[{index}]")
            if found is not None:
                return found
    return None
