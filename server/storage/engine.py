"""Building SQLAlchemy engines for the two supported backends (nothing is built at import time).

SQLite (the default, one file ``umevo.sqlite`` in the data directory) gets, on every
connection: WAL journal mode, foreign keys on, a busy timeout, checkpoints left to
`Storage.checkpoint` (with a large automatic one as a backstop), and SQLAlchemy-controlled
transactions (``BEGIN`` for reads, ``BEGIN IMMEDIATE`` for writes, so a writer takes the lock
up front instead of failing halfway). Postgres is reached through ``postgresql+psycopg://``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import ArgumentError

from server.storage.errors import InvalidArgument

SQLITE_FILENAME = "umevo.sqlite"
#: How long a SQLite connection waits for another writer before giving up.
SQLITE_BUSY_TIMEOUT_MS = 10_000
#: WAL size (pages) at which a commit checkpoints by itself. Far above what a run writes
#: between two `Storage.checkpoint` calls, so commits rarely pay for a checkpoint: only a
#: backstop for processes that never call it.
SQLITE_AUTOCHECKPOINT_PAGES = 16_384
#: Pooled SQLite connections kept open: one per thread of the API's thread pool (AnyIO's 40)
#: plus the coordinator's, so concurrent requests reuse connections instead of opening (and
#: running the PRAGMAs above on) a new one past the default 5 and closing it after each use.
SQLITE_POOL_SIZE = 48
#: Execution option marking a connection whose transactions write (SQLite: BEGIN IMMEDIATE).
WRITE_OPTION = "umevo_write"

_URL_HELP = "use sqlite:////abs/path/umevo.sqlite or postgresql+psycopg://user@host:5432/db"


def sqlite_url_for(data_dir: Path) -> str:
    """The URL of the default SQLite database file inside ``data_dir``."""
    return URL.create(
        "sqlite", database=str(Path(data_dir).expanduser().absolute() / SQLITE_FILENAME)
    ).render_as_string()


def normalise_url(url: str) -> URL:
    """Parse ``url``; bare ``postgresql://``/``postgres://`` get the psycopg 3 driver."""
    try:
        parsed = make_url(url)
    except ArgumentError as exc:
        raise InvalidArgument(f"database URL {url!r} cannot be parsed; {_URL_HELP}") from exc
    backend, _, driver = parsed.drivername.partition("+")
    if backend in ("postgresql", "postgres"):
        if driver not in ("", "psycopg"):
            raise InvalidArgument(
                f"database URL driver {parsed.drivername!r} is not installed; "
                "use postgresql+psycopg://"
            )
        return parsed.set(drivername="postgresql+psycopg")
    if backend == "sqlite" and driver in ("", "pysqlite"):
        return parsed
    raise InvalidArgument(f"unsupported database URL scheme {parsed.drivername!r}; {_URL_HELP}")


def create_engine_for(
    url: str, *, sqlite_foreign_keys: bool = True, **engine_kwargs: Any
) -> Engine:
    """Create an engine for ``url`` with the per-connection settings described above.

    ``sqlite_foreign_keys=False`` is only for migrations, which rebuild SQLite tables in batch
    mode and check the foreign keys themselves afterwards.
    """
    parsed = normalise_url(url)
    if parsed.get_backend_name() == "postgresql":
        engine_kwargs.setdefault("pool_pre_ping", True)
        return create_engine(parsed, **engine_kwargs)

    database = parsed.database or ""
    in_memory = database in ("", ":memory:") or parsed.query.get("mode") == "memory"
    if not in_memory:
        Path(database).expanduser().parent.mkdir(parents=True, exist_ok=True)
    connect_args = dict(engine_kwargs.pop("connect_args", {}))
    # Pooled connections are handed to one thread at a time; the pool makes that safe.
    connect_args.setdefault("check_same_thread", False)
    if not in_memory and "poolclass" not in engine_kwargs:
        engine_kwargs.setdefault("pool_size", SQLITE_POOL_SIZE)
    engine = create_engine(parsed, connect_args=connect_args, **engine_kwargs)
    _install_sqlite_hooks(engine, foreign_keys=sqlite_foreign_keys, wal=not in_memory)
    return engine


def _install_sqlite_hooks(engine: Engine, *, foreign_keys: bool, wal: bool) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Stop the sqlite3 module from issuing its own (late, implicit) BEGIN; _on_begin does.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
            cursor.execute(f"PRAGMA foreign_keys = {'ON' if foreign_keys else 'OFF'}")
            if wal:
                cursor.execute("PRAGMA journal_mode = WAL")
                cursor.execute("PRAGMA synchronous = NORMAL")
                cursor.execute(f"PRAGMA wal_autocheckpoint = {SQLITE_AUTOCHECKPOINT_PAGES}")
        finally:
            cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        write = connection.get_execution_options().get(WRITE_OPTION, False)
        connection.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")
