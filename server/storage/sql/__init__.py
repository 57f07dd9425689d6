"""The SQLAlchemy implementation of the storage contract (SQLite and Postgres).

Concurrency: every write runs in its own transaction (on SQLite ``BEGIN IMMEDIATE``, so
writers queue on the busy timeout); on Postgres rows are locked in one order — experiment,
then generation, then its tasks and individuals — so concurrent writers never deadlock.
Compare-and-set updates (``WHERE fitness IS NULL``, lease conditions) make the first writer
win under READ COMMITTED.
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime

from server.storage import codec
from server.storage.base import Storage
from server.storage.engine import create_engine_for
from server.storage.sql.experiments import ExperimentsMixin
from server.storage.sql.generations import GenerationsMixin
from server.storage.sql.identities import IdentitiesMixin
from server.storage.sql.tasks import TasksMixin


class SqlStorage(ExperimentsMixin, GenerationsMixin, TasksMixin, IdentitiesMixin, Storage):
    """:class:`Storage` on a SQLAlchemy engine; see the contract for the guarantees.

    Build it with ``SqlStorage(create_engine_for(url))`` or ``SqlStorage.from_url(url)`` on a
    database migrated with ``server.storage.migrate.upgrade``.
    """

    @classmethod
    def from_url(cls, url: str, *, clock: Callable[[], datetime] = codec.utcnow) -> SqlStorage:
        return cls(create_engine_for(url), clock=clock)


__all__ = ["SqlStorage"]
