"""The exceptions of :mod:`server.client`, one tree so a notebook can catch as wide as it likes::

    ClientError                 base of everything the client raises
    ├── ServerUnreachable       no answer: the server is down, or the URL is wrong (or is
    │                           another web server's: its answer is not umevo's JSON)
    ├── ApiError                the server answered 4xx/5xx; .status, .code, .items, .field, .fix
    │   ├── InvalidRequest      400/422 a spec or parameter the server refuses (field, bound, fix)
    │   ├── Unauthorized        401 no token, or one the server does not know
    │   ├── Forbidden           403 the token may not do this (another user's experiment)
    │   ├── NotFound            404 no such experiment, generation or individual
    │   ├── Conflict            409 contradicts what is stored (idempotency key reused, ...)
    │   ├── PayloadTooLarge     413 the spec is larger than the server accepts
    │   ├── ConfirmationRequired 428 the spec's compute needs confirming (submit(confirm=True))
    │   ├── QuotaExceeded       429 the token's experiments or core-hours in flight are at a quota
    │   └── ServerError         5xx the server or a service behind it (Redis) failed
    ├── SpecError               a spec the client cannot read or send (missing file, NaN, ...)
    ├── MissingDependency       an optional package a call needs (pandas) is not installed
    ├── WaitTimeout             wait() gave up before the experiment ended
    └── ExperimentFailed        wait() saw the experiment end failed or cancelled

An :class:`ApiError` carries the server's error body (``{"code", "detail": [{"field",
"message", "value", "fix"}]}``, see docs/API.md) as :class:`ErrorItem` s; ``str(error)`` reads
as the lines ``field: message`` and ``fix: ...``. The short names read as what happened, hence
``noqa: N818``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import httpx


class ClientError(Exception):
    """Base of every error of :mod:`server.client`."""


class ServerUnreachable(ClientError):  # noqa: N818
    """The request got no answer (connection refused, DNS, timeout), or one from a server that
    is not umevo's (HTML, or an error without umevo's error body)."""

    def __init__(self, message: str, url: str) -> None:
        super().__init__(message)
        self.url = url


@dataclass(frozen=True)
class ErrorItem:
    """One problem the server names: the field, what is wrong, the value sent, the fix."""

    field: str | None
    message: str
    value: Any = None
    fix: str | None = None


class ApiError(ClientError):
    """The server refused the request or failed answering it.

    ``status`` is the HTTP status, ``code`` the server's kind ('invalid_request',
    'not_found', ...), ``items`` every problem it named; ``field`` and ``fix`` are the first
    item's, the ones to read when there is one problem.
    """

    def __init__(self, status: int, code: str, items: list[ErrorItem], text: str = "") -> None:
        self.status = status
        self.code = code
        self.items = items
        self.text = text
        super().__init__(self._describe())

    @property
    def field(self) -> str | None:
        return self.items[0].field if self.items else None

    @property
    def fix(self) -> str | None:
        return self.items[0].fix if self.items else None

    @property
    def message(self) -> str:
        return self.items[0].message if self.items else self.text

    def _describe(self) -> str:
        if not self.items:
            return f"the server answered {self.status}: {self.text[:500]}"
        lines = [f"the server refused the request ({self.status} {self.code}):"]
        for item in self.items:
            lines.append(f"  {item.field}: {item.message}" if item.field else f"  {item.message}")
            if item.fix and item.fix not in item.message:
                lines.append(f"    fix: {item.fix}")
        return "\n".join(lines)


class InvalidRequest(ApiError):  # noqa: N818
    """400 or 422: the spec or a parameter is out of bounds; ``field`` and ``fix`` say which."""


class Unauthorized(ApiError):  # noqa: N818
    """401: no token was sent, or the server does not know it."""


class Forbidden(ApiError):  # noqa: N818
    """403: the token is valid but may not do this."""


class NotFound(ApiError):  # noqa: N818
    """404: no such experiment, generation or individual."""


class Conflict(ApiError):  # noqa: N818
    """409: the request contradicts what is stored."""


class PayloadTooLarge(ApiError):  # noqa: N818
    """413: the request body is larger than the server accepts."""


class ConfirmationRequired(ApiError):  # noqa: N818
    """428: the spec is estimated above the server's UMEVO_CONFIRM_CORE_HOURS; submit it with
    ``confirm=True`` to start it anyway."""


class QuotaExceeded(ApiError):  # noqa: N818
    """429: the token's unfinished experiments or core-hours in flight are at a quota; wait for
    one to finish (``field`` names the setting)."""


class ServerError(ApiError):
    """5xx: the server, or a service behind it, failed; retrying later may help."""


class SpecError(ClientError):
    """A spec the client cannot read or send; nothing was submitted."""


class MissingDependency(ClientError, ImportError):  # noqa: N818
    """An optional package the call needs is not installed; the message names the install."""


class WaitTimeout(ClientError):  # noqa: N818
    """:meth:`Client.wait` gave up; the experiment (``.experiment``, as last read) runs on."""

    def __init__(self, message: str, experiment: dict[str, Any]) -> None:
        super().__init__(message)
        self.experiment = experiment


class ExperimentFailed(ClientError):  # noqa: N818
    """:meth:`Client.wait` saw the experiment end 'failed' or 'cancelled' (``.experiment``)."""

    def __init__(self, message: str, experiment: dict[str, Any]) -> None:
        super().__init__(message)
        self.experiment = experiment


_BY_STATUS: dict[int, type[ApiError]] = {
    400: InvalidRequest,
    401: Unauthorized,
    403: Forbidden,
    404: NotFound,
    409: Conflict,
    413: PayloadTooLarge,
    422: InvalidRequest,
    428: ConfirmationRequired,
    429: QuotaExceeded,
}


def is_umevo_error(response: httpx.Response) -> bool:
    """Whether an error response carries umevo's error body ``{"code", "detail"}``."""
    try:
        body = response.json()
    except ValueError:
        return False
    return isinstance(body, dict) and "code" in body and "detail" in body


def api_error(response: httpx.Response) -> ApiError:
    """The :class:`ApiError` subclass for an error response, with the items of its body."""
    status = response.status_code
    cls = _BY_STATUS.get(status, ServerError if status >= 500 else ApiError)
    code = ""
    items: list[ErrorItem] = []
    try:
        body = response.json()
    except ValueError:
        body = None
    if isinstance(body, dict):
        code = str(body.get("code", ""))
        detail = body.get("detail")
        if isinstance(detail, list):
            items = [_item(entry) for entry in detail]
        elif detail is not None:
            items = [ErrorItem(field=None, message=str(detail))]
    return cls(status, code, items, text=response.text)


def _item(entry: Any) -> ErrorItem:
    if not isinstance(entry, dict):
        return ErrorItem(field=None, message=str(entry))
    field = entry.get("field")
    fix = entry.get("fix")
    return ErrorItem(
        field=None if field is None else str(field),
        message=str(entry.get("message", "")),
        value=entry.get("value"),
        fix=None if fix is None else str(fix),
    )
