"""Alembic environment for umevo (``render_as_batch=True`` so migrations work on SQLite).

Programmatic runs (``server.storage.migrate.upgrade``) hand over a connection in
``config.attributes["connection"]``. From the command line the URL comes from
``alembic -x url=...``, else ``UMEVO_DATABASE_URL``, else ``sqlalchemy.url`` in alembic.ini.
"""

from __future__ import annotations

import os
from logging.config import fileConfig
from typing import Any

from alembic import context
from sqlalchemy import Connection

from server.storage.errors import MigrationError
from server.storage.migrate import migration_connection
from server.storage.models import Base

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    url = (
        context.get_x_argument(as_dictionary=True).get("url")
        or os.environ.get("UMEVO_DATABASE_URL")
        or config.get_main_option("sqlalchemy.url")
    )
    if not url:
        raise MigrationError(
            "no database URL: run 'umevo db upgrade', pass 'alembic -x url=sqlite:////path/"
            "umevo.sqlite upgrade head', or set UMEVO_DATABASE_URL"
        )
    return url


def _configure(**kwargs: Any) -> None:
    context.configure(
        target_metadata=target_metadata, render_as_batch=True, compare_type=True, **kwargs
    )


def _run(connection: Connection) -> None:
    # DDL is transactional on both backends (SQLAlchemy emits BEGIN on SQLite).
    _configure(connection=connection, transactional_ddl=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_offline() -> None:
    _configure(url=_url(), literal_binds=True, dialect_opts={"paramstyle": "named"})
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    with migration_connection(_url()) as connection:
        _run(connection)


if config.config_file_name is not None and "connection" not in config.attributes:
    fileConfig(config.config_file_name, disable_existing_loggers=False)

if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
