"""Engine construction: URLs and the per-connection SQLite settings."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
from sqlalchemy import text

from server.storage import InvalidArgument, create_engine_for, sqlite_url_for
from server.storage.engine import SQLITE_BUSY_TIMEOUT_MS, SQLITE_POOL_SIZE, normalise_url


def test_sqlite_url_points_at_umevo_sqlite_in_the_data_directory(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path / "data dir")
    assert url == f"sqlite:///{tmp_path / 'data dir' / 'umevo.sqlite'}"


def test_every_sqlite_connection_uses_wal_foreign_keys_and_a_busy_timeout(tmp_path: Path) -> None:
    engine = create_engine_for(sqlite_url_for(tmp_path / "new" / "data"))
    try:
        for _ in range(2):  # two distinct pooled connections
            with engine.connect() as first, engine.connect() as second:
                for connection in (first, second):
                    assert connection.scalar(text("PRAGMA journal_mode")) == "wal"
                    assert connection.scalar(text("PRAGMA foreign_keys")) == 1
                    assert connection.scalar(text("PRAGMA busy_timeout")) == SQLITE_BUSY_TIMEOUT_MS
        assert (tmp_path / "new" / "data" / "umevo.sqlite").is_file()
    finally:
        engine.dispose()


def test_a_sqlite_file_keeps_a_connection_per_api_thread_open_for_reuse(tmp_path: Path) -> None:
    engine = create_engine_for(sqlite_url_for(tmp_path))
    try:
        with contextlib.ExitStack() as stack:
            for _ in range(SQLITE_POOL_SIZE):  # as many at once as the API's threads use
                stack.enter_context(engine.connect())
        # Returned, none closed: the next requests reuse them instead of connecting again.
        assert engine.pool.checkedin() == SQLITE_POOL_SIZE
    finally:
        engine.dispose()


def test_postgres_urls_get_the_psycopg_driver_and_others_are_refused() -> None:
    assert normalise_url("postgresql://u@h/db").drivername == "postgresql+psycopg"
    assert normalise_url("postgres://u@h/db").drivername == "postgresql+psycopg"
    with pytest.raises(InvalidArgument, match="postgresql\\+psycopg"):
        normalise_url("mysql://u@h/db")
    with pytest.raises(InvalidArgument, match="not installed"):
        normalise_url("postgresql+psycopg2://u@h/db")
