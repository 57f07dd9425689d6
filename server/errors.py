"""Errors of the umevo service and the one place that maps them to HTTP responses.

Routes raise; :func:`install_error_handlers` turns every error into the same JSON body,
``{"code": "...", "detail": [{"field", "message", "value", "fix"}]}``::

    UmevoError              400 (base; never raised as is)
    ├── InvalidRequest      422 a request the server refuses (a spec above a server limit)
    ├── Unauthorized        401 no or a wrong bearer token (adds WWW-Authenticate: Bearer)
    ├── Forbidden           403 the token may not do this
    ├── NotFoundError       404 no such experiment, generation or individual
    ├── ConflictError       409 contradicts what is stored (idempotency key reused, bad transition)
    ├── PayloadTooLarge     413 the request body exceeds UMEVO_MAX_BODY_BYTES
    └── ServiceUnavailable  503 a backing service (Redis) cannot be reached

Storage errors map too (``NotFound`` 404, ``InvalidTransition``/``Conflict`` 409,
``SchemaNotReady`` 503 naming ``umevo db upgrade``, other ``StorageError`` 422), and so does
pydantic's ``RequestValidationError`` (422), each item naming the field, the value, the bound
and the fix. Anything else is a bug: it is logged with its
traceback and answered with a bare 500 that leaks nothing. The short names (no ``Error``
suffix) read as HTTP statuses, hence ``noqa: N818``.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from server.storage.errors import (
    Conflict,
    InvalidTransition,
    NotFound,
    SchemaNotReady,
    StorageError,
)

log = logging.getLogger("umevo.api")

_MAX_VALUE_CHARS = 200
_FIELD_PREFIX = re.compile(r"^([A-Za-z_][\w.\[\]]*)=")


class ErrorItem(BaseModel):
    """One problem: which field, what was sent, what is wrong and how to fix it."""

    field: str | None = Field(description="dotted path of the offending field, if any")
    message: str = Field(description="what is wrong, naming the field, the value and the bound")
    value: Any = Field(default=None, description="the value sent (omitted when large)")
    fix: str | None = Field(default=None, description="what to do instead")


class ErrorResponse(BaseModel):
    """The body of every error response."""

    code: str = Field(description="machine-readable kind, e.g. 'invalid_request', 'not_found'")
    detail: list[ErrorItem]


class UmevoError(Exception):
    """Base of the service's errors; ``status_code`` and ``code`` say how it is answered."""

    status_code = 400
    code = "bad_request"

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        fix: str | None = None,
        value: Any = None,
        items: Sequence[ErrorItem] | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.field = field
        self.fix = fix
        self.value = value
        self.items = list(items) if items else []

    @property
    def headers(self) -> dict[str, str] | None:
        return None

    def detail(self) -> list[ErrorItem]:
        if self.items:
            return self.items
        return [
            ErrorItem(
                field=self.field, message=self.message, value=_json_safe(self.value), fix=self.fix
            )
        ]


class InvalidRequest(UmevoError):  # noqa: N818
    status_code = 422
    code = "invalid_request"


class Unauthorized(UmevoError):  # noqa: N818
    status_code = 401
    code = "unauthorized"

    @property
    def headers(self) -> dict[str, str] | None:
        return {"WWW-Authenticate": "Bearer"}


class Forbidden(UmevoError):  # noqa: N818
    status_code = 403
    code = "forbidden"


class NotFoundError(UmevoError):
    status_code = 404
    code = "not_found"


class ConflictError(UmevoError):
    status_code = 409
    code = "conflict"


class PayloadTooLarge(UmevoError):  # noqa: N818
    status_code = 413
    code = "payload_too_large"


class ServiceUnavailable(UmevoError):  # noqa: N818
    status_code = 503
    code = "service_unavailable"


def error_body(code: str, items: Sequence[ErrorItem]) -> dict[str, Any]:
    # Errors quote what the client sent, which may hold lone surrogates that UTF-8 cannot
    # carry, or NaN that JSON cannot: escape those rather than fail the error response.
    safe = [ErrorItem.model_validate(_printable(item.model_dump())) for item in items]
    return ErrorResponse(code=code, detail=safe).model_dump(mode="json")


def _printable(value: Any) -> Any:
    if isinstance(value, str):
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, dict):
        return {_printable(k): _printable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_printable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def error_response(
    status_code: int,
    code: str,
    items: Sequence[ErrorItem],
    headers: Mapping[str, str] | None = None,
) -> JSONResponse:
    return JSONResponse(error_body(code, items), status_code=status_code, headers=headers)


# -- the handlers ------------------------------------------------------------------------------


def install_error_handlers(app: FastAPI) -> None:
    """Map every error the service can raise to one JSON shape (see the module docstring)."""
    app.add_exception_handler(UmevoError, _umevo_error)
    app.add_exception_handler(StorageError, _storage_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected_error)


async def _umevo_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, UmevoError)
    return error_response(exc.status_code, exc.code, exc.detail(), exc.headers)


async def _storage_error(request: Request, exc: Exception) -> JSONResponse:
    message = str(exc)
    if isinstance(exc, NotFound):
        fix = "check the id; GET /experiments lists the experiments"
        return error_response(
            404,
            "not_found",
            [ErrorItem(field=exc.kind, message=message, value=_json_safe(exc.key), fix=fix)],
        )
    if isinstance(exc, InvalidTransition):
        hint = message.split(": ", 1)[1] if ": " in message else None
        item = ErrorItem(field="status", message=message, value=exc.current, fix=hint)
        return error_response(409, "invalid_transition", [item])
    if isinstance(exc, Conflict):
        return error_response(409, "conflict", [ErrorItem(field=None, message=message)])
    if isinstance(exc, SchemaNotReady):
        log.error("%s %s: %s", request.method, request.url.path, message)
        fix = f"the service's operator must {exc.fix} (UMEVO_DATABASE_URL); then retry"
        item = ErrorItem(field="database", message=message, value=exc.current, fix=fix)
        return error_response(503, "service_unavailable", [item])
    return error_response(422, "invalid_request", [ErrorItem(field=None, message=message)])


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    items = describe_validation_errors(exc.errors())
    return error_response(422, "invalid_request", items)


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 404:
        message = f"no route {request.method} {request.url.path}"
        fix = "see /docs or /openapi.json for the routes"
    elif exc.status_code == 405:
        message = f"{request.method} is not allowed on {request.url.path}"
        fix = "see /docs or /openapi.json for the methods of each route"
    else:
        message, fix = str(exc.detail), None
    code = {404: "not_found", 405: "method_not_allowed", 401: "unauthorized"}.get(
        exc.status_code, "http_error"
    )
    return error_response(
        exc.status_code, code, [ErrorItem(field=None, message=message, fix=fix)], exc.headers
    )


async def _unexpected_error(request: Request, exc: Exception) -> JSONResponse:
    log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    item = ErrorItem(
        field=None,
        message="internal server error; it has been logged",
        fix="retry later, and report it if it persists",
    )
    return error_response(500, "internal_error", [item])


# -- pydantic errors as messages that say what to do -------------------------------------------


def describe_validation_errors(errors: Sequence[Mapping[str, Any]]) -> list[ErrorItem]:
    """One :class:`ErrorItem` per pydantic error, naming the field, value, bound and fix."""
    return [_describe(error) for error in errors]


def _field_of(loc: Sequence[Any]) -> str | None:
    parts = list(loc)
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text or None


def _describe(error: Mapping[str, Any]) -> ErrorItem:
    kind = str(error.get("type", ""))
    value = error.get("input")
    field = _field_of(error.get("loc", ()))
    if kind == "value_error":
        # Core validators already write "field=value problem; fix": keep their words, name
        # the most specific field they mention and offer the part after "; " as the fix.
        message = str(error.get("msg", "")).removeprefix("Value error, ")
        match = _FIELD_PREFIX.match(message)
        if match and (field is None or match.group(1).startswith(field)):
            field = match.group(1)
        elif field and not message.startswith(field):
            message = f"{field}: {message}"
        fix = message.partition("; ")[2] or None
        return ErrorItem(field=field, message=message, value=_json_safe(value), fix=fix)
    if kind == "json_invalid":
        ctx = error.get("ctx") or {}
        position = tuple(error.get("loc", ()))[-1:] or ("?",)
        problem = f"the body is not valid JSON ({ctx.get('error', 'decode error')} at "
        problem += f"position {position[0]})"
        fix = "send the spec as one JSON object with Content-Type: application/json"
        return ErrorItem(field=None, message=f"{problem}; {fix}", value=None, fix=fix)
    problem, fix = _problem_and_fix(kind, field or "the body", value, error)
    return ErrorItem(field=field, message=f"{problem}; {fix}", value=_json_safe(value), fix=fix)


def _problem_and_fix(kind: str, name: str, value: Any, error: Mapping[str, Any]) -> tuple[str, str]:
    ctx: Mapping[str, Any] = error.get("ctx") or {}
    shown = f"{name}={_short_repr(value)}"
    if kind in ("greater_than_equal", "greater_than", "less_than_equal", "less_than"):
        return _bound_message(kind, shown, value, ctx)
    if kind in ("string_too_short", "string_too_long", "too_short", "too_long"):
        return _length_message(kind, shown, name, ctx)
    if kind == "finite_number":
        return f"{shown} is not a finite number", "give a finite number (no NaN or Infinity)"
    if kind == "extra_forbidden":
        return (
            f"{shown} is not a spec field",
            f"remove {name}: server-managed fields such as status cannot be set, and "
            "/openapi.json lists the ExperimentSpec fields",
        )
    if kind == "missing":
        return f"{name} is required but missing", f"add {name}"
    if kind in ("literal_error", "enum"):
        return f"{shown} is not one of {ctx.get('expected')}", f"use {ctx.get('expected')}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return (
            f"{name} must be a JSON object, not {_json_type(value)}",
            f"send {name} as a mapping of its fields",
        )
    wanted = {
        "int_parsing": "a whole number",
        "int_type": "a whole number",
        "int_from_float": "a whole number",
        "float_parsing": "a number",
        "float_type": "a number",
        "bool_parsing": "true or false",
        "bool_type": "true or false",
        "string_type": "a string",
        "list_type": "a JSON array",
        "tuple_type": "a JSON array",
    }.get(kind)
    if wanted is not None:
        return f"{shown} is not {wanted}", f"give {name} as {wanted}"
    return f"{shown}: {error.get('msg', 'invalid')}", "see the schema in /openapi.json"


def _bound_message(kind: str, shown: str, value: Any, ctx: Mapping[str, Any]) -> tuple[str, str]:
    if isinstance(value, float) and not math.isfinite(value):
        return f"{shown} is not a finite number", "give a finite number"
    if kind == "greater_than_equal":
        bound = ctx.get("ge")
        return f"{shown} is below the minimum {bound}", f"raise it to at least {bound}"
    if kind == "greater_than":
        bound = ctx.get("gt")
        return f"{shown} must be greater than {bound}", f"raise it above {bound}"
    if kind == "less_than_equal":
        bound = ctx.get("le")
        return f"{shown} exceeds the limit {bound}", f"lower it to at most {bound}"
    bound = ctx.get("lt")
    return f"{shown} must be less than {bound}", f"lower it below {bound}"


def _length_message(kind: str, shown: str, name: str, ctx: Mapping[str, Any]) -> tuple[str, str]:
    unit = "characters" if kind.startswith("string") else "items"
    if kind.endswith("too_short"):
        bound = ctx.get("min_length")
        return f"{shown} has fewer than {bound} {unit}", f"give {name} at least {bound} {unit}"
    bound = ctx.get("max_length")
    return f"{name} has more than {bound} {unit}", f"shorten {name} to at most {bound} {unit}"


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "an array"
    return type(value).__name__


def _short_repr(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    else:
        try:
            text = json.dumps(value, allow_nan=False, default=repr)
        except ValueError:
            text = repr(value)
    return text if len(text) <= _MAX_VALUE_CHARS else text[: _MAX_VALUE_CHARS - 3] + "..."


def _json_safe(value: Any) -> Any:
    """``value`` if it is small, finite JSON; a string for NaN/Infinity; None when too large."""
    if isinstance(value, float) and not math.isfinite(value):
        return _short_repr(value)
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return _short_repr(value)
    return value if len(text) <= _MAX_VALUE_CHARS else None
