"""End-to-end fixtures: real databases (SQLite, and Postgres when reachable) and Redis."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.server.storage.conftest import (  # noqa: F401
    empty_database_url,
    fresh_postgres_database,
    postgres_admin,
)
from tests.services import REDIS_URL, redis_connection


@pytest.fixture
def redis_url() -> Iterator[str]:
    redis_connection().close()
    yield REDIS_URL


@pytest.fixture(params=["sqlite", "postgres"])
def backend(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


@pytest.fixture
def empty_database_url_postgres(postgres_admin):  # noqa: F811
    """A fresh, empty Postgres database (dropped afterwards)."""
    with fresh_postgres_database(postgres_admin) as url:
        yield url
