"""The public Python client of a umevo server: ``from server.client import Client``.

:mod:`server.client.client` has the calls, :mod:`server.client.results` the shapes they read
back (``History``: numpy arrays per generation; ``Organiser``: the best individual) and
:mod:`server.client.errors` the exception tree. README.md "From Python (notebooks)" shows a
session; examples/client.py runs one.
"""

from server.client.client import DEFAULT_SERVER, FINAL_STATUSES, Client, resolve_token
from server.client.errors import (
    ApiError,
    ClientError,
    ConfirmationRequired,
    Conflict,
    ErrorItem,
    ExperimentFailed,
    Forbidden,
    InvalidRequest,
    MissingDependency,
    NotFound,
    PayloadTooLarge,
    QuotaExceeded,
    ServerError,
    ServerUnreachable,
    SpecError,
    Unauthorized,
    WaitTimeout,
)
from server.client.results import History, Organiser

__all__ = [
    "DEFAULT_SERVER",
    "FINAL_STATUSES",
    "ApiError",
    "Client",
    "ClientError",
    "ConfirmationRequired",
    "Conflict",
    "ErrorItem",
    "ExperimentFailed",
    "Forbidden",
    "History",
    "InvalidRequest",
    "MissingDependency",
    "NotFound",
    "Organiser",
    "PayloadTooLarge",
    "QuotaExceeded",
    "ServerError",
    "ServerUnreachable",
    "SpecError",
    "Unauthorized",
    "WaitTimeout",
    "resolve_token",
]
