"""End-to-end fixtures: real databases (SQLite, and Postgres when reachable) and Redis."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from redis import Redis
from redis.exceptions import RedisError

from tests.server.storage.conftest import empty_database_url, postgres_admin  # noqa: F401

REDIS_URL = os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


def _missing(reason: str) -> None:
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}. CI=true, so this test must run, not skip.")
    pytest.skip(reason)


@pytest.fixture
def redis_url() -> Iterator[str]:
    try:
        Redis.from_url(REDIS_URL, socket_timeout=2).ping()
    except RedisError as exc:
        _missing(f"Redis is not reachable at {REDIS_URL} ({exc}); start it")
    yield REDIS_URL


@pytest.fixture(params=["sqlite", "postgres"])
def backend(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    return name


@pytest.fixture
def empty_database_url_postgres(postgres_admin, tmp_path):  # noqa: F811
    """A fresh, empty Postgres database (dropped afterwards)."""
    import uuid

    from sqlalchemy import make_url, text

    from tests.server.storage.conftest import POSTGRES_URL

    name = f"umevo_test_{uuid.uuid4().hex[:16]}"
    with postgres_admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)
    finally:
        with postgres_admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
