"""Running the Alembic migrations programmatically (``umevo db upgrade``, the server's start).

The schema exists only in ``migrations/`` at the repository root; ``UMEVO_MIGRATIONS_DIR``
points elsewhere (e.g. for an installation without the source tree). An upgrade runs in one
transaction holding a migration lock (Postgres advisory lock; SQLite ``BEGIN IMMEDIATE``), so
two processes upgrading at once are safe, and a failed upgrade leaves the previous schema.

:func:`require_current` is what a server or coordinator runs before it uses a database it does
not migrate itself (Postgres): it refuses, with :class:`SchemaNotReady` naming the revision,
the head and ``umevo db upgrade``, a database that was never migrated or is behind.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, Engine, text
from sqlalchemy.pool import NullPool

from server.storage.database import ensure_reachable
from server.storage.engine import WRITE_OPTION, create_engine_for
from server.storage.errors import MigrationError, SchemaNotReady

MIGRATIONS_DIR_ENV = "UMEVO_MIGRATIONS_DIR"
_DEFAULT_MIGRATIONS_DIR = Path(__file__).resolve().parents[2] / "migrations"
_PG_MIGRATION_LOCK = 0x756D65766F  # "umevo"


def migrations_dir() -> Path:
    """The Alembic script directory (the folder holding ``env.py`` and ``versions/``)."""
    override = os.environ.get(MIGRATIONS_DIR_ENV)
    path = Path(override).expanduser() if override else _DEFAULT_MIGRATIONS_DIR
    if not (path / "env.py").is_file():
        raise MigrationError(
            f"Alembic migrations not found at {path} (no env.py); run from a source checkout "
            f"or set {MIGRATIONS_DIR_ENV} to the folder holding env.py and versions/"
        )
    return path


def alembic_config(url: str | None = None) -> Config:
    """An Alembic config without an ini file, so the host's logging setup stays untouched."""
    config = Config()
    config.set_main_option("script_location", str(migrations_dir()))
    if url is not None:
        config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


@contextmanager
def migration_connection(url: str) -> Iterator[Connection]:
    """A connection inside one write transaction that holds the migration lock.

    SQLite foreign keys are off (batch mode rebuilds tables) and checked before COMMIT.
    """
    engine = create_engine_for(url, sqlite_foreign_keys=False, poolclass=NullPool)
    try:
        with engine.execution_options(**{WRITE_OPTION: True}).begin() as connection:
            if connection.dialect.name == "postgresql":
                connection.execute(
                    text("SELECT pg_advisory_xact_lock(:key)"), {"key": _PG_MIGRATION_LOCK}
                )
            yield connection
            if connection.dialect.name == "sqlite":
                broken = connection.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
                if broken:
                    raise MigrationError(
                        f"the migration left {len(broken)} row(s) violating foreign keys, e.g. "
                        f"{tuple(broken[0])}; it was rolled back"
                    )
    finally:
        engine.dispose()


def upgrade(url: str, revision: str = "head") -> None:
    """Migrate the database at ``url`` to ``revision``; a no-op when it is already there."""
    config = alembic_config(url)
    with migration_connection(url) as connection:
        config.attributes["connection"] = connection
        command.upgrade(config, revision)


def current_revision(url: str) -> str | None:
    """The revision the database is at, or None for a database never migrated."""
    engine = create_engine_for(url, poolclass=NullPool)
    try:
        with engine.connect() as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()


def head_revision() -> str:
    """The newest revision in ``migrations/versions``."""
    return _script_head(migrations_dir())


@functools.cache
def _script_head(folder: Path) -> str:
    # Parsing the revision files once per folder: /health asks on every call.
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    if head is None:
        raise MigrationError(f"no revisions in {folder / 'versions'}")
    return head


def schema_problem(connection: Connection) -> SchemaNotReady | None:
    """Why the schema behind ``connection`` cannot be used by this umevo, or None if it is at
    the head revision. Read with Alembic's own bookkeeping (the ``alembic_version`` table)."""
    current = MigrationContext.configure(connection).get_current_revision()
    head = head_revision()
    if current == head:
        return None
    if current is None:
        state = "not migrated (no revision"
    elif current in _known_revisions():
        state = f"behind (revision {current}"
    else:
        return SchemaNotReady(
            f"the database schema is at revision {current}, which this umevo does not know "
            f"(its newest is {head}; a newer umevo migrated it)",
            current,
            head,
            fix="install that newer umevo",
        )
    return SchemaNotReady(
        f"the database schema is {state}, head {head})", current, head, fix="run umevo db upgrade"
    )


def check_schema(engine: Engine) -> None:
    """Raise :class:`SchemaNotReady` unless the database of ``engine`` is at the head."""
    with engine.connect() as connection:
        problem = schema_problem(connection)
    if problem is not None:
        raise problem


def require_current(url: str) -> None:
    """Check before use that ``url`` can be reached (:class:`DatabaseUnavailable` with the next
    step otherwise) and is migrated to the head (:class:`SchemaNotReady` otherwise)."""
    ensure_reachable(url)
    engine = create_engine_for(url, poolclass=NullPool)
    try:
        check_schema(engine)
    finally:
        engine.dispose()


def _known_revisions() -> set[str]:
    script = ScriptDirectory.from_config(alembic_config())
    return {revision.revision for revision in script.walk_revisions()}
