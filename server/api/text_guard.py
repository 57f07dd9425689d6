"""ASGI middleware refusing, once for every route, input that no storage backend can hold.

- A path with a control character (NUL above all: PostgreSQL refuses it in text) names no
  resource: 404, on every backend alike, before any query runs.
- A query parameter with one is a 422 naming the parameter.
- A JSON body with an integer longer than Python converts (``sys.get_int_max_str_digits()``,
  4,300 digits by default) is a 422 naming where the integer is, not a parser crash.

Free-text fields of the spec carry their own rule (``core/fields.py``); YAML spec texts are
checked by their loader (``server/specs/load.py``).
"""

from __future__ import annotations

import json
import re
import sys
from typing import Any
from urllib.parse import parse_qsl

from starlette.types import ASGIApp, Receive, Scope, Send

from core.fields import describe_unstorable, first_unstorable
from server.api.middleware import replaying
from server.errors import ErrorItem, error_response

_DIGITS = re.compile(rb"\d+")


class RefuseUnstorableInput:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        refusal = _path_refusal(scope["path"]) or _query_refusal(scope.get("query_string", b""))
        if refusal is None and _is_json(scope):
            body, receive = await _buffered(receive)
            refusal = _long_integer_refusal(body)
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, code, item = refusal
        await error_response(status, code, [item])(scope, receive, send)


_Refusal = tuple[int, str, ErrorItem]


def _path_refusal(path: str) -> _Refusal | None:
    found = first_unstorable(path)
    if found is None:
        return None
    item = ErrorItem(
        field=None,
        message=f"no resource at this path: it {describe_unstorable(found)}",
        fix="ids are printable text such as exp-1a2b3c; GET /experiments lists them",
    )
    return 404, "not_found", item


def _query_refusal(query: bytes) -> _Refusal | None:
    text = query.decode("latin-1")
    for name, value in parse_qsl(text, keep_blank_values=True):
        for part in (name, value):
            found = first_unstorable(part)
            if found is not None:
                item = ErrorItem(
                    field=name if first_unstorable(name) is None else None,
                    message=f"the query parameter {name!r} {describe_unstorable(found)}",
                    fix="send printable characters only; see /docs for each parameter",
                )
                return 422, "invalid_request", item
    return None


def _is_json(scope: Scope) -> bool:
    for name, value in scope.get("headers", []):
        if name == b"content-type":
            return b"json" in value.lower()
    return False


async def _buffered(receive: Receive) -> tuple[bytes, Receive]:
    """The whole body (already bounded by BodySizeLimit, outside) and a receive replaying it."""
    chunks: list[bytes] = []
    more = True
    while more:
        message = await receive()
        if message["type"] != "http.request":
            break
        chunks.append(message.get("body", b""))
        more = bool(message.get("more_body", False))
    body = b"".join(chunks)
    return body, replaying(body, receive)


class _LongInteger:
    def __init__(self, digits: int) -> None:
        self.digits = digits


def _long_integer_refusal(body: bytes) -> _Refusal | None:
    limit = sys.get_int_max_str_digits()
    if limit == 0 or not any(len(m) > limit for m in _DIGITS.findall(body)):
        return None  # the common case: no run of digits that long anywhere in the body

    def parse_int(literal: str) -> Any:
        digits = len(literal.lstrip("-"))
        return _LongInteger(digits) if digits > limit else int(literal)

    try:
        parsed = json.loads(body, parse_int=parse_int)
    except ValueError:
        return None  # not JSON (or digits inside a string): the route's own parsing reports it
    found = _first_long_integer(parsed, ())
    if found is None:
        return None
    path, digits = found
    field = ".".join(str(p) for p in path) or None
    item = ErrorItem(
        field=field,
        message=f"{field or 'the body'} is an integer of {digits} digits, above the "
        f"{limit} digits any field could accept",
        fix="send a number within the field's bounds; see /openapi.json",
    )
    return 422, "invalid_request", item


def _first_long_integer(
    value: Any, path: tuple[str | int, ...]
) -> tuple[tuple[Any, ...], int] | None:
    if isinstance(value, _LongInteger):
        return path, value.digits
    items: list[tuple[str | int, Any]] = []
    if isinstance(value, dict):
        items = list(value.items())
    elif isinstance(value, list):
        items = list(enumerate(value))
    for key, child in items:
        found = _first_long_integer(child, (*path, key))
        if found is not None:
            return found
    return None
