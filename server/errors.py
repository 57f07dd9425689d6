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
    ├── ConfirmationRequired 428 a submission above UMEVO_CONFIRM_CORE_HOURS, unconfirmed
    ├── QuotaExceeded       429 the token's experiments or core-hours in flight are at a quota
    └── ServiceUnavailable  503 a backing service (Redis) cannot be reached

Storage errors map too (``NotFound`` 404, ``InvalidTransition``/``Conflict`` 409,
``SchemaNotReady`` 503 naming ``umevo db upgrade``, other ``StorageError`` 422), and so does
pydantic's ``RequestValidationError`` (422), each item naming the field, the value, the bound
and the fix (worded by :mod:`server.specs.problems`, which the CLI shares). Anything else is a
bug: it is logged with its
traceback and answered with a bare 500 that leaks nothing. The short names (no ``Error``
suffix) read as HTTP statuses, hence ``noqa: N818``.
"""

from __future__ import annotations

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
from starlette.routing import Match

from core.spec import ExperimentSpec
from server.specs.problems import ErrorItem, describe_validation_errors, json_safe
from server.storage.errors import (
    Conflict,
    InvalidTransition,
    NotFound,
    SchemaNotReady,
    StorageError,
)

__all__ = [
    "ConfirmationRequired",
    "ConflictError",
    "ErrorItem",
    "ErrorResponse",
    "Forbidden",
    "InvalidRequest",
    "NotFoundError",
    "PayloadTooLarge",
    "QuotaExceeded",
    "ServiceUnavailable",
    "UmevoError",
    "Unauthorized",
    "describe_validation_errors",
    "error_body",
    "error_response",
    "install_error_handlers",
]

log = logging.getLogger("umevo.api")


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
                field=self.field, message=self.message, value=json_safe(self.value), fix=self.fix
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


class ConfirmationRequired(UmevoError):  # noqa: N818
    status_code = 428
    code = "confirmation_required"


class QuotaExceeded(UmevoError):  # noqa: N818
    status_code = 429
    code = "quota_exceeded"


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
            [ErrorItem(field=exc.kind, message=message, value=json_safe(exc.key), fix=fix)],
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
    # The only request body is the spec, so its model resolves "did you mean" for unknown fields.
    items = describe_validation_errors(exc.errors(), ExperimentSpec)
    return error_response(422, "invalid_request", items)


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 404:
        message = f"no route {request.method} {request.url.path}"
        fix = "see /docs or /openapi.json for the routes"
    elif exc.status_code == 405:
        allowed = _allowed_methods(request)
        message = f"{request.method} is not allowed on {request.url.path}"
        fix = f"use {', '.join(allowed)}; see /docs for the methods of each route"
        # Starlette's Allow names only the first route that matched the path; list them all.
        headers = {**(exc.headers or {}), "Allow": ", ".join(allowed)}
        return error_response(
            405, "method_not_allowed", [ErrorItem(field=None, message=message, fix=fix)], headers
        )
    else:
        message, fix = str(exc.detail), None
    code = {404: "not_found", 405: "method_not_allowed", 401: "unauthorized"}.get(
        exc.status_code, "http_error"
    )
    return error_response(
        exc.status_code, code, [ErrorItem(field=None, message=message, fix=fix)], exc.headers
    )


def _allowed_methods(request: Request) -> list[str]:
    """The methods the OpenAPI schema lists for the request's path (GET implies HEAD), else
    those of the app's routes that match it (a mounted app: GET and HEAD)."""
    paths: dict[str, dict[str, Any]] = request.app.openapi().get("paths", {})
    path = request.url.path
    # A literal path (/experiments/validate) wins over a template that also matches it.
    ordered = sorted(paths.items(), key=lambda item: item[0] != path)
    for template, operations in ordered:
        pattern = "".join(
            "[^/]+" if part.startswith("{") else re.escape(part)
            for part in re.split(r"(\{[^/{}]+\})", template)
        )
        if re.fullmatch(pattern, path):
            methods = {method.upper() for method in operations}
            if "GET" in methods:
                methods.add("HEAD")
            return sorted(methods)
    # Paths outside the schema (the dashboard, the docs pages): the routes that match it.
    # (A fresh scope: a Mount has rewritten the request's root_path on its way in.)
    scope = {"type": "http", "path": path, "root_path": "", "method": request.method}
    served: set[str] = set()
    for route in request.app.router.routes:
        if route.matches(scope)[0] is not Match.NONE:
            served |= getattr(route, "methods", None) or {"GET", "HEAD"}
    return sorted(served)


async def _unexpected_error(request: Request, exc: Exception) -> JSONResponse:
    log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    item = ErrorItem(
        field=None,
        message="internal server error; it has been logged",
        fix="retry later, and report it if it persists",
    )
    return error_response(500, "internal_error", [item])
