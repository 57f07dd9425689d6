"""Fixtures running the storage contract suite against every backend.

``backend`` is parametrised over SQLite (a fresh file per test) and Postgres (a fresh,
uniquely named database per test on ``UMEVO_TEST_POSTGRES_URL``, default the local server,
dropped afterwards). Without a reachable Postgres the postgres tests skip, except under
``CI=true``, where they fail: CI must not pass by skipping them.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import OperationalError
from sqlalchemy.pool import NullPool

from server.storage import SqlStorage, sqlite_url_for
from server.storage.migrate import upgrade
from tests.services import service_missing

POSTGRES_URL = os.environ.get(
    "UMEVO_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


class FakeClock:
    """A controllable aware-UTC clock; every reading advances it by one millisecond so that
    rows created one after another have distinct, ordered timestamps."""

    def __init__(self, start: datetime = datetime(2030, 1, 1, tzinfo=UTC)) -> None:
        self.now = start

    def __call__(self) -> datetime:
        self.now += timedelta(milliseconds=1)
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += timedelta(seconds=seconds)


@pytest.fixture(scope="session")
def postgres_admin() -> Iterator[Engine]:
    """An AUTOCOMMIT engine on the maintenance database, to create and drop test databases."""
    engine = create_engine(
        POSTGRES_URL,
        isolation_level="AUTOCOMMIT",
        poolclass=NullPool,
        connect_args={"connect_timeout": 3},
    )
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except OperationalError as exc:
        where = make_url(POSTGRES_URL).render_as_string(hide_password=True)
        reason = (
            f"PostgreSQL is not reachable at {where} ({exc.orig}); start it or point "
            "UMEVO_TEST_POSTGRES_URL at a server"
        )
        service_missing(reason)
    yield engine
    engine.dispose()


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


@pytest.fixture
def empty_database_url(
    backend: str, tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[str]:
    """The URL of a new, empty (never migrated) database on ``backend``."""
    if backend == "sqlite":
        yield sqlite_url_for(tmp_path / "data")
        return
    admin: Engine = request.getfixturevalue("postgres_admin")
    with fresh_postgres_database(admin) as url:
        yield url


@contextmanager
def fresh_postgres_database(admin: Engine) -> Iterator[str]:
    """The URL of a new, empty Postgres database, dropped on exit."""
    name = f"umevo_test_{uuid.uuid4().hex[:16]}"
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


@pytest.fixture
def database_url(empty_database_url: str) -> str:
    """A new database migrated to head with ``upgrade``."""
    upgrade(empty_database_url)
    return empty_database_url


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def storage(database_url: str, clock: FakeClock) -> Iterator[SqlStorage]:
    store = SqlStorage.from_url(database_url, clock=clock)
    try:
        yield store
    finally:
        store.close()
