"""ASGI middleware: a write needs a valid bearer token before anything looks at its path.

Every method but GET, HEAD and OPTIONS is a write, except ``POST /experiments/validate`` (a
read that takes a body, open unless ``UMEVO_AUTH_READS``). Without a valid token a write is
answered 401, whatever its path holds: a control character, a malformed id, or no route at
all, so a stranger learns nothing of which paths exist or what they accept. With one, the
request goes on to the path and body checks (``text_guard``) and to its route, whose
``require_writer`` checks the token again and says whose it is.
"""

from __future__ import annotations

from fastapi.security.utils import get_authorization_scheme_param
from starlette.types import ASGIApp, Receive, Scope, Send

from server.api.deps import identify_bearer
from server.api.token import TokenTable
from server.errors import Unauthorized, error_response

READS = frozenset({"GET", "HEAD", "OPTIONS"})
#: Writes by method that are reads by nature (they store nothing): their own auth applies.
OPEN_WRITES = frozenset({("POST", "/experiments/validate")})


class AuthBeforePaths:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not _needs_token(scope):
            await self.app(scope, receive, send)
            return
        tokens: TokenTable | None = getattr(scope["app"].state, "tokens", None)
        if tokens is None:  # not started (lifespan) yet: the route's own check answers
            await self.app(scope, receive, send)
            return
        try:
            identify_bearer(tokens, _bearer(scope))
        except Unauthorized as refused:
            response = error_response(
                refused.status_code, refused.code, refused.detail(), refused.headers
            )
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)


def _needs_token(scope: Scope) -> bool:
    method = str(scope["method"]).upper()
    return method not in READS and (method, scope["path"]) not in OPEN_WRITES


def _bearer(scope: Scope) -> str | None:
    """The token of an ``Authorization: Bearer`` header, as ``HTTPBearer`` reads it."""
    for name, value in scope.get("headers", []):
        if name == b"authorization":
            scheme, token = get_authorization_scheme_param(value.decode("latin-1"))
            return token if scheme.lower() == "bearer" and token else None
    return None
