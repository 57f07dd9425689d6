"""Reaching the configured database before using it: one line on what is wrong, and creating it.

:func:`ensure_reachable` opens one connection and turns a driver failure into
:class:`DatabaseUnavailable` whose message names the server (never the password), what failed
and the next step: a database that does not exist yet (``createdb``, ``CREATE DATABASE`` or
``umevo db upgrade --create``), a refused login, an unreachable server. :func:`create_database`
is that ``--create``: on Postgres ``CREATE DATABASE`` from the ``postgres`` maintenance
database; on SQLite the file's folder (SQLite creates the file itself).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from sqlalchemy import text
from sqlalchemy.engine import URL
from sqlalchemy.exc import DBAPIError
from sqlalchemy.pool import NullPool

from server.storage.engine import create_engine_for, normalise_url
from server.storage.errors import DatabaseUnavailable

#: The database every Postgres server has, to connect to while the target does not exist yet.
MAINTENANCE_DATABASE = "postgres"
#: Seconds a Postgres connection attempt may take before the server counts as unreachable.
CONNECT_TIMEOUT_S = 10

_FATAL = re.compile(r"FATAL:\s+(.*)", re.DOTALL)


def describe_failure(url: str, exc: DBAPIError) -> DatabaseUnavailable:
    """What a failed connection to ``url`` means for its user, as one line with the fix."""
    parsed = normalise_url(url)
    raw = str(exc.orig if exc.orig is not None else exc)
    if parsed.get_backend_name() != "postgresql":
        return DatabaseUnavailable(
            f"cannot open the SQLite database {parsed.database} ({_first_line(raw)}); check that "
            "its folder exists and is writable, or run umevo db upgrade --create"
        )
    where = _server(parsed)
    fatal = _FATAL.search(raw)
    reason = _first_line(fatal.group(1) if fatal else raw.removeprefix("connection failed: "))
    if "does not exist" in reason and reason.startswith("database"):
        name = parsed.database or ""
        return DatabaseUnavailable(
            f'the database "{name}" does not exist on PostgreSQL at {where}; create it with '
            f"'{_createdb(parsed)}' (or CREATE DATABASE \"{name}\"; in psql), or run "
            "umevo db upgrade --create",
            missing_database=True,
        )
    if "authentication failed" in reason or "role" in reason or "password" in reason:
        return DatabaseUnavailable(
            f"PostgreSQL at {where} refused the login of user {parsed.username!r} ({reason}); "
            "fix the user and password in UMEVO_DATABASE_URL"
        )
    return DatabaseUnavailable(
        f"cannot reach PostgreSQL at {where} ({reason}); start the server, or fix the host and "
        "port in UMEVO_DATABASE_URL"
    )


def ensure_reachable(url: str) -> None:
    """Open and close one connection to ``url``; :class:`DatabaseUnavailable` if that fails."""
    engine = create_engine_for(url, poolclass=NullPool, **_connect_args(url))
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except DBAPIError as exc:
        raise describe_failure(url, exc) from exc
    finally:
        engine.dispose()


def create_database(url: str) -> bool:
    """Create the database ``url`` names unless it exists; True if this call created it.

    Postgres: ``CREATE DATABASE`` (with AUTOCOMMIT, which it needs) over a connection to the
    maintenance database as the same user. SQLite: the folder of the file.
    """
    parsed = normalise_url(url)
    if parsed.get_backend_name() != "postgresql":
        database = parsed.database or ""
        if database in ("", ":memory:"):
            return False
        folder = Path(database).expanduser().parent
        existed = folder.is_dir()
        folder.mkdir(parents=True, exist_ok=True)
        return not existed
    name = parsed.database
    if not name:
        raise DatabaseUnavailable(
            "UMEVO_DATABASE_URL names no database; end it with /DBNAME, e.g. "
            "postgresql+psycopg://user@host:5432/umevo"
        )
    maintenance = parsed.set(database=MAINTENANCE_DATABASE).render_as_string(hide_password=False)
    engine = create_engine_for(
        maintenance, isolation_level="AUTOCOMMIT", poolclass=NullPool, **_connect_args(url)
    )
    try:
        with engine.connect() as connection:
            exists = connection.execute(
                text("SELECT 1 FROM pg_database WHERE datname = :name"), {"name": name}
            ).first()
            if exists:
                return False
            quoted = connection.dialect.identifier_preparer.quote_identifier(name)
            connection.execute(text(f"CREATE DATABASE {quoted}"))
            return True
    except DBAPIError as exc:
        failure = describe_failure(maintenance, exc)
        if "permission denied" in str(exc.orig):
            failure = DatabaseUnavailable(
                f"user {parsed.username!r} may not create databases on PostgreSQL at "
                f"{_server(parsed)}; ask an administrator to run '{_createdb(parsed)}'"
            )
        raise failure from exc
    finally:
        engine.dispose()


def _connect_args(url: str) -> dict[str, Any]:
    if normalise_url(url).get_backend_name() != "postgresql":
        return {}
    return {"connect_args": {"connect_timeout": CONNECT_TIMEOUT_S}}


def _server(parsed: URL) -> str:
    return f"{parsed.host or 'localhost'}:{parsed.port or 5432}"


def _createdb(parsed: URL) -> str:
    words = ["createdb", "-h", parsed.host or "localhost", "-p", str(parsed.port or 5432)]
    if parsed.username:
        words += ["-U", parsed.username]
    return " ".join([*words, parsed.database or "DBNAME"])


def _first_line(message: str) -> str:
    return message.strip().splitlines()[0].strip() if message.strip() else "no detail"
