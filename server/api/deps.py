"""The shared dependencies of the routes, named once.

Everything comes from ``app.state`` (set by :func:`server.app.create_app`'s lifespan), never
from module globals, so each app (and each test) has its own storage and settings.

They are ``async def`` although they never await: FastAPI runs a plain ``def`` dependency in
its thread pool, one hop there and back per dependency and request, and under load each hop
waits for a thread and the GIL (benchmarks/api_latency.py). These only read ``app.state``.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.api.read_cache import ReadCache
from server.api.token import TokenTable
from server.errors import Unauthorized
from server.settings import Settings
from server.storage.base import Storage

_TOKEN = (
    "the server's token (UMEVO_API_TOKEN, or the file api-token in its data_dir: "
    "the administrator), or a user's own token from UMEVO_API_TOKENS_FILE"
)
_bearer = HTTPBearer(auto_error=False, description=_TOKEN)
#: The scheme reads declare; server/api/openapi.py keeps it only with UMEVO_AUTH_READS.
READ_SCHEME = "ReadBearer"
_read_bearer = HTTPBearer(auto_error=False, scheme_name=READ_SCHEME, description=_TOKEN)


async def get_storage(request: Request) -> Storage:
    storage: Storage | None = getattr(request.app.state, "storage", None)
    if storage is None:
        raise RuntimeError("the app has no storage; was it started (lifespan) via create_app?")
    return storage


async def get_app_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_read_cache(request: Request) -> ReadCache:
    cache: ReadCache | None = getattr(request.app.state, "read_cache", None)
    if cache is None:
        raise RuntimeError("the app has no read cache; was it started (lifespan) via create_app?")
    return cache


StorageDep = Annotated[Storage, Depends(get_storage)]
ReadCacheDep = Annotated[ReadCache, Depends(get_read_cache)]
SettingsDep = Annotated[Settings, Depends(get_app_settings)]
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
ReadCredentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_read_bearer)]


def _check_token(request: Request, credentials: HTTPAuthorizationCredentials | None) -> str:
    tokens: TokenTable = request.app.state.tokens
    return identify_bearer(tokens, None if credentials is None else credentials.credentials)


def identify_bearer(tokens: TokenTable, token: str | None) -> str:
    """The identity of a bearer ``token`` (None: none was sent); :class:`Unauthorized`
    naming the header and where the token is otherwise."""
    server_token = "UMEVO_API_TOKEN or the file api-token in the server's data_dir"
    where = f"the token is in {server_token}"
    if tokens.per_user:
        where = f"use your own token (from the server's operator) or the one in {server_token}"
    if token is None:
        raise Unauthorized(
            "this request needs the API token",
            field="Authorization",
            fix=f"send 'Authorization: Bearer <token>'; {where}",
        )
    identity = tokens.identify(token)
    if identity is None:
        raise Unauthorized(
            "the bearer token is not valid for this server",
            field="Authorization",
            fix=f"send a token this server knows; {where}",
        )
    return identity


async def require_writer(request: Request, credentials: Credentials) -> str:
    """The identity of a valid token (401 otherwise); every write depends on it.

    ``"default"`` (:data:`server.api.token.ADMIN_IDENTITY`) for the server's own token, else
    the user's name from ``UMEVO_API_TOKENS_FILE``.
    """
    return _check_token(request, credentials)


async def require_reader(request: Request, credentials: ReadCredentials) -> str | None:
    """Reads are open unless ``auth_reads``; then they need a valid token (any user's)."""
    settings: Settings = request.app.state.settings
    if not settings.auth_reads:
        return None
    return _check_token(request, credentials)


Writer = Annotated[str, Depends(require_writer)]


# -- request bodies ----------------------------------------------------------------------------


class _NonFinite:
    def __init__(self, literal: str) -> None:
        self.literal = literal


def _non_finite_paths(value: object, path: tuple[str | int, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(value, _NonFinite):
        return [(*path, value.literal)]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _non_finite_paths(v, (*path, k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _non_finite_paths(v, (*path, i))]
    return []


async def finite_json_body(request: Request) -> None:
    """Refuse NaN / Infinity in a JSON body (Python's parser accepts them; JSON does not).

    Runs before the body model is validated, so the error names where the literal is.
    """
    body = await request.body()
    try:
        parsed = json.loads(body, parse_constant=_NonFinite)
    except ValueError:
        return  # not JSON: the body model's validation reports it
    found = _non_finite_paths(parsed)
    if found:
        raise RequestValidationError(
            [
                {
                    "type": "finite_number",
                    "loc": ("body", *path[:-1]),
                    "msg": "Input should be a finite number",
                    "input": float(path[-1].replace("Infinity", "inf")),
                }
                for path in found
            ]
        )


FiniteBody = Depends(finite_json_body)
"""Use as ``_: Annotated[None, FiniteBody]`` after the auth parameter."""
