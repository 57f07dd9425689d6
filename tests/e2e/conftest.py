"""End-to-end fixtures: real databases (SQLite, and Postgres when reachable) and Redis."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from redis import Redis
from redis.exceptions import RedisError

from tests.server.storage.conftest import (  # noqa: F401
    empty_database_url,
    fresh_postgres_database,
    postgres_admin,
)
from tests.services import service_missing

REDIS_URL = os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


@pytest.fixture
def redis_url() -> Iterator[str]:
    try:
        Redis.from_url(REDIS_URL, socket_timeout=2).ping()
    except RedisError as exc:
        service_missing(f"Redis is not reachable at {REDIS_URL} ({exc}); start it")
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
