"""The public Python client of a umevo server: ``from server.client import Client``.

See :mod:`server.client.client` for the calls and :mod:`server.client.errors` for the
exception tree; README.md "From Python (notebooks)" shows a session.
"""

from server.client.client import DEFAULT_SERVER, FINAL_STATUSES, Client, resolve_token
from server.client.errors import (
    ApiError,
    ClientError,
    Conflict,
    ErrorItem,
    ExperimentFailed,
    Forbidden,
    InvalidRequest,
    NotFound,
    PayloadTooLarge,
    ServerError,
    ServerUnreachable,
    SpecError,
    Unauthorized,
    WaitTimeout,
)

__all__ = [
    "DEFAULT_SERVER",
    "FINAL_STATUSES",
    "ApiError",
    "Client",
    "ClientError",
    "Conflict",
    "ErrorItem",
    "ExperimentFailed",
    "Forbidden",
    "InvalidRequest",
    "NotFound",
    "PayloadTooLarge",
    "ServerError",
    "ServerUnreachable",
    "SpecError",
    "Unauthorized",
    "WaitTimeout",
    "resolve_token",
]
