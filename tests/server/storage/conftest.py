"""Fixtures running the storage contract suite against every backend.

``backend`` is parametrised over SQLite (a fresh file per test) and Postgres (a fresh,
uniquely named database per test on the server of ``UMEVO_TEST_POSTGRES_URL``, see
``tests.services``, dropped afterwards). Without a usable Postgres the postgres tests skip
saying why, except under ``CI=true``, where they fail: CI must not pass by skipping them.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from sqlalchemy import Engine, text

from server.storage import SqlStorage, sqlite_url_for
from server.storage.migrate import upgrade
from tests.services import POSTGRES_URL, postgres_admin_engine, postgres_database_url

__all__ = ["POSTGRES_URL"]  # where older tests import it from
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
    """An AUTOCOMMIT engine on the test server, to create and drop test databases."""
    engine = postgres_admin_engine()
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
        yield postgres_database_url(name)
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
