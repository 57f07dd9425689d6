"""The shared machinery of the SQL storage: sessions, the clock, and row helpers."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from datetime import datetime
from typing import Any

from sqlalchemy import Connection, Engine, or_
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.sql.expression import Executable

from server.storage import codec, migrate
from server.storage.engine import WRITE_OPTION
from server.storage.errors import InvalidArgument, NotFound, SchemaNotReady
from server.storage.models import (
    Base,
    ExperimentRow,
    GenerationRow,
)

MAX_PAGE = 1000


class SqlBase:
    """Engine, read/write sessions and clock shared by the SQL storage mixins.

    ``clock`` returns the current aware UTC time (tests pass a fake one for lease expiry).
    """

    def __init__(self, engine: Engine, *, clock: Callable[[], datetime] = codec.utcnow) -> None:
        self._engine = engine
        self._clock = clock
        self._reader = sessionmaker(engine, expire_on_commit=False)
        self._write_engine = engine.execution_options(**{WRITE_OPTION: True})
        self._writer = sessionmaker(self._write_engine, expire_on_commit=False)
        self._epoch = 0
        self._epoch_lock = threading.Lock()

    @property
    def engine(self) -> Engine:
        return self._engine

    def close(self) -> None:
        """Close the engine's pooled connections."""
        self._engine.dispose()

    def _read(self) -> AbstractContextManager[Session]:
        return self._transaction(self._reader)

    @contextmanager
    def _write(self) -> Iterator[Session]:
        try:
            with self._transaction(self._writer) as session:
                yield session
        finally:
            self._moved_epoch()

    def _moved_epoch(self) -> None:
        # After the commit (or rollback) of a write: a read begun before it is stale from now.
        with self._epoch_lock:
            self._epoch += 1

    def write_epoch(self) -> int:
        return self._epoch

    @contextmanager
    def _transaction(self, sessions: sessionmaker[Session]) -> Iterator[Session]:
        try:
            with sessions.begin() as session:
                yield session
        except DBAPIError as exc:
            problem = self._schema_error(exc)
            if problem is None:
                raise
            raise problem from exc

    @contextmanager
    def _write_connection(self) -> Iterator[Connection]:
        """A write transaction on a Core connection, without an ORM session: for the hot
        paths of a run, which use Core statements only. It moves the write epoch as `_write`
        does."""
        try:
            with self._write_engine.begin() as connection:
                yield connection
        except DBAPIError as exc:
            problem = self._schema_error(exc)
            if problem is None:
                raise
            raise problem from exc
        finally:
            self._moved_epoch()

    def _schema_error(self, exc: DBAPIError) -> SchemaNotReady | None:
        """A missing table means the schema is gone or was never migrated: say so (with the
        revision and ``umevo db upgrade``) instead of passing the driver's error on."""
        if not _missing_table(exc):
            return None
        try:
            with self._engine.connect() as connection:
                problem = migrate.schema_problem(connection)
        except DBAPIError:
            return None
        return problem

    def check_schema(self) -> None:
        migrate.check_schema(self._engine)

    def checkpoint(self, *, truncate: bool = False) -> None:
        if self._engine.dialect.name != "sqlite":
            return
        mode = "TRUNCATE" if truncate else "PASSIVE"
        # On the DBAPI connection: SQLite refuses a checkpoint inside the transaction that
        # SQLAlchemy would begin first (and it needs none).
        connection = self._engine.raw_connection()
        try:
            connection.cursor().execute(f"PRAGMA wal_checkpoint({mode})").close()
        finally:
            connection.close()

    def _now(self) -> datetime:
        return codec.check_aware(self._clock(), "clock()")

    def _insert_ignore(self, session: Session, model: type[Base], values: dict[str, Any]) -> bool:
        """INSERT the row unless its key exists; True if inserted (race-free on both backends).

        Only for tables whose key is given (no server-generated id, whose implicit RETURNING
        would hide the row count on Postgres).
        """
        insert = pg_insert if session.get_bind().dialect.name == "postgresql" else sqlite_insert
        statement = (
            insert(model)
            .values(**values)
            .on_conflict_do_nothing()
            # SQLAlchemy only keeps the DBAPI rowcount of an INSERT when asked to.
            .execution_options(preserve_rowcount=True)
        )
        return rows_changed(session, statement) == 1


# -- helpers -----------------------------------------------------------------------------------


def _missing_table(exc: DBAPIError) -> bool:
    # Postgres: SQLSTATE 42P01 undefined_table; SQLite has no codes, only the message.
    if getattr(exc.orig, "sqlstate", None) == "42P01":
        return True
    return "no such table" in str(exc.orig)


def rows_changed(session: Session, statement: Executable) -> int:
    """Run an INSERT/UPDATE in the session's transaction; the number of rows it changed."""
    return session.connection().execute(statement).rowcount


def experiment_row(session: Session, experiment_id: str, *, lock: bool = False) -> ExperimentRow:
    row = session.get(ExperimentRow, experiment_id, with_for_update=lock)
    if row is None:
        raise NotFound("experiment", experiment_id)
    return row


def generation_row(
    session: Session, experiment_id: str, generation: int, *, lock: bool = False
) -> GenerationRow:
    row = session.get(GenerationRow, (experiment_id, generation), with_for_update=lock)
    if row is None:
        raise NotFound("generation", f"{experiment_id}/{generation}")
    return row


def lease_available(owner: str, now: datetime) -> Any:
    """SQL condition: the lease is free, expired, or already ``owner``'s."""
    return or_(
        ExperimentRow.lease_owner.is_(None),
        ExperimentRow.lease_owner == owner,
        ExperimentRow.lease_expires_at.is_(None),
        ExperimentRow.lease_expires_at <= now,
    )


def check_page(limit: int, offset: int) -> None:
    if not 1 <= limit <= MAX_PAGE:
        raise InvalidArgument(f"limit={limit} is outside 1..{MAX_PAGE}; page with offset")
    check_index(offset, "offset")


def check_index(value: int, field: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidArgument(f"{field}={value!r} must be an integer >= 0")
