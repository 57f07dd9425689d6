"""The OpenAPI schema, made to say exactly what the server does.

FastAPI derives the schema from the routes; three things it would get wrong here are put
right after it is built (once, then cached):

- Bearer auth is declared only where it is required: writes always, reads only with
  ``UMEVO_AUTH_READS``. Reads depend on a scheme of their own (:data:`READ_SCHEME`) so that
  they can be told apart here; it becomes the writes' scheme, or goes.
- Every operation with a body may answer 400 when the body cannot be parsed at all.
- Every error response is JSON (:class:`server.errors.ErrorResponse`), also on routes whose
  success is a PNG.

``tests/server/api/test_fuzz.py`` holds the server to the result with every schemathesis check.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from server.api.deps import READ_SCHEME
from server.settings import Settings

_ERROR_SCHEMA = {"$ref": "#/components/schemas/ErrorResponse"}
_UNPARSEABLE = {
    "description": "the body could not be parsed",
    "content": {"application/json": {"schema": _ERROR_SCHEMA}},
}


def install_openapi(app: FastAPI, settings: Settings) -> None:
    """Replace ``app.openapi`` with the corrected schema (see the module docstring)."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(
                title=app.title, version=app.version, summary=app.summary, routes=app.routes
            )
            correct_schema(schema, auth_reads=settings.auth_reads)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def correct_schema(schema: dict[str, Any], auth_reads: bool) -> None:
    schemes: dict[str, Any] = schema.get("components", {}).get("securitySchemes", {})
    read_scheme = schemes.pop(READ_SCHEME, None)
    write_scheme = next(iter(schemes), None)
    if auth_reads and write_scheme is None and read_scheme is not None:
        schemes[READ_SCHEME], write_scheme = read_scheme, READ_SCHEME
    for path_item in schema.get("paths", {}).values():
        for operation in path_item.values():
            _correct_security(operation, write_scheme if auth_reads else None)
            if "requestBody" in operation:
                operation["responses"].setdefault("400", _UNPARSEABLE)
            _errors_as_json(operation["responses"])


def _correct_security(operation: dict[str, Any], reads_become: str | None) -> None:
    kept: list[dict[str, Any]] = []
    for requirement in operation.get("security", []):
        if READ_SCHEME in requirement:
            requirement = {reads_become: []} if reads_become else {}
        if requirement and requirement not in kept:
            kept.append(requirement)
    if kept:
        operation["security"] = kept
    elif "security" in operation:
        del operation["security"]
        operation["responses"].pop("401", None)  # an open route never answers 401


def _errors_as_json(responses: dict[str, Any]) -> None:
    for status, response in responses.items():
        if not status.isdigit() or int(status) < 400:
            continue
        content = response.get("content", {})
        schemas = [media["schema"] for media in content.values() if "schema" in media]
        schema = schemas[0] if schemas else _ERROR_SCHEMA
        response["content"] = {"application/json": {"schema": schema}}
