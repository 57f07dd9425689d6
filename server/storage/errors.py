"""Errors raised by the storage layer.

Every error derives from :class:`StorageError`, so a caller (the REST exception handler, the
CLI) can map the whole family in one place::

    StorageError
    ├── NotFound             the experiment / generation asked for does not exist
    ├── InvalidTransition    a status change the lifecycle forbids (e.g. resume a completed run)
    ├── Conflict             a write that contradicts what is stored (same id, other spec)
    ├── IncompleteGeneration completing a generation whose individuals are not all evaluated
    ├── InvalidArgument      a value the storage refuses (also a ValueError)
    ├── MigrationError       the schema cannot be found, upgraded or checked
    │   └── SchemaNotReady   the database was never migrated, or is not at the head revision
    └── DatabaseUnavailable  the database server cannot be reached, refuses the login, or the
                             database does not exist

The short names (no ``Error`` suffix) are part of the storage contract, hence ``noqa: N818``.
Driver errors (``sqlalchemy.exc.DBAPIError``) that survive the retries of
:func:`server.storage.retry.retrying` propagate unchanged.
"""

from __future__ import annotations


class StorageError(Exception):
    """Base class of every error the storage layer raises on purpose."""


class NotFound(StorageError, LookupError):  # noqa: N818
    """The requested object does not exist; ``kind`` and ``key`` name it."""

    def __init__(self, kind: str, key: object, hint: str = "") -> None:
        self.kind = kind
        self.key = key
        message = f"{kind} {key!r} not found"
        super().__init__(f"{message}; {hint}" if hint else message)


class InvalidTransition(StorageError):  # noqa: N818
    """An experiment status change the lifecycle does not allow."""

    def __init__(self, experiment_id: str, current: str, requested: str, hint: str) -> None:
        self.experiment_id = experiment_id
        self.current = current
        self.requested = requested
        super().__init__(
            f"experiment {experiment_id!r} cannot go from {current!r} to {requested!r}: {hint}"
        )


class Conflict(StorageError):  # noqa: N818
    """A write that contradicts data already stored under the same key."""


class IncompleteGeneration(StorageError):  # noqa: N818
    """``complete_generation`` was called while some individuals have no fitness yet."""

    def __init__(self, experiment_id: str, generation: int, missing: int) -> None:
        self.experiment_id = experiment_id
        self.generation = generation
        self.missing = missing
        super().__init__(
            f"generation {generation} of experiment {experiment_id!r} still has {missing} "
            "unevaluated individual(s); record their results (or a penalty fitness) first"
        )


class InvalidArgument(StorageError, ValueError):  # noqa: N818
    """A value the storage refuses to store; the message names the field and the bound."""


class MigrationError(StorageError):
    """The Alembic migrations cannot be located, applied or verified."""


class SchemaNotReady(MigrationError):  # noqa: N818
    """The database's schema is missing or not at the migrations' head; the message says which
    revision it is at and what to run (``umevo db upgrade``)."""

    def __init__(self, message: str, current: str | None, head: str, fix: str) -> None:
        self.current = current
        self.head = head
        self.fix = fix
        super().__init__(f"{message}: {fix}")


class DatabaseUnavailable(StorageError):  # noqa: N818
    """The database cannot be used at all: the server is unreachable, the login is refused or
    the database does not exist. The message names the server (never the password) and the
    next step; ``missing_database`` is True when only ``CREATE DATABASE`` is lacking."""

    def __init__(self, message: str, *, missing_database: bool = False) -> None:
        self.missing_database = missing_database
        super().__init__(message)
