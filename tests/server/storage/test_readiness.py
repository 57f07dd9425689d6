"""Checking a database before use: reachable, existing, at the migrations' head; and the
checkpoint that truncates SQLite's write-ahead log at the end of a run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from sqlalchemy import Engine, text
from sqlalchemy.engine import make_url

from server.storage import DatabaseUnavailable, SchemaNotReady, SqlStorage, sqlite_url_for
from server.storage.database import create_database, ensure_reachable
from server.storage.engine import create_engine_for
from server.storage.migrate import (
    MIGRATIONS_DIR_ENV,
    head_revision,
    migrations_dir,
    require_current,
    upgrade,
)
from server.storage.models import Base
from tests.services import POSTGRES_URL, postgres_server

HEAD = head_revision()
LATER = "9999_later"
NEXT_REVISION = f'''"""a later revision that changes nothing (tests only)"""

revision = "{LATER}"
down_revision = "{HEAD}"
branch_labels = None
depends_on = None


def upgrade() -> None:
    pass


def downgrade() -> None:
    pass
'''


def later_migrations(tmp_path: Path) -> Path:
    """A copy of the migrations with one more (empty) revision: the head moves past HEAD."""
    folder = tmp_path / "migrations"
    shutil.copytree(migrations_dir(), folder, ignore=shutil.ignore_patterns("__pycache__"))
    (folder / "versions" / f"{LATER}.py").write_text(NEXT_REVISION)
    return folder


def set_revision(url: str, revision: str) -> None:
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(text("UPDATE alembic_version SET version_num = :r"), {"r": revision})
    finally:
        engine.dispose()


def test_a_never_migrated_database_is_refused_naming_umevo_db_upgrade(
    empty_database_url: str,
) -> None:
    with pytest.raises(SchemaNotReady) as refused:
        require_current(empty_database_url)
    assert str(refused.value) == (
        f"the database schema is not migrated (no revision, head {HEAD}): run umevo db upgrade"
    )


def test_a_migrated_database_passes_the_check(database_url: str) -> None:
    require_current(database_url)  # raises nothing
    storage = SqlStorage.from_url(database_url)
    try:
        storage.check_schema()
    finally:
        storage.close()


def test_a_schema_behind_the_head_names_its_revision_and_the_head(
    database_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(MIGRATIONS_DIR_ENV, str(later_migrations(tmp_path)))
    with pytest.raises(SchemaNotReady) as refused:
        require_current(database_url)
    assert str(refused.value) == (
        f"the database schema is behind (revision {HEAD}, head {LATER}): run umevo db upgrade"
    )
    upgrade(database_url)  # what the message says to do
    require_current(database_url)


def test_a_schema_from_a_newer_umevo_says_to_install_it(database_url: str) -> None:
    set_revision(database_url, "0099_future")
    with pytest.raises(SchemaNotReady) as refused:
        require_current(database_url)
    message = str(refused.value)
    assert "revision 0099_future, which this umevo does not know" in message
    assert message.endswith("install that newer umevo")


def test_a_table_dropped_under_a_running_storage_is_reported_as_schema_not_ready(
    storage: SqlStorage,
) -> None:
    storage.create_experiment({"name": "before"}, seed=1, name="before")
    with storage.engine.begin() as connection:  # someone dropped the schema
        Base.metadata.drop_all(connection)
        connection.execute(text("DROP TABLE alembic_version"))
    with pytest.raises(SchemaNotReady, match=r"not migrated .*: run umevo db upgrade$"):
        storage.list_experiments(limit=1)
    with pytest.raises(SchemaNotReady, match="run umevo db upgrade"):
        storage.create_experiment({"name": "after"}, seed=1, name="after")


def test_a_missing_postgres_database_is_named_with_how_to_create_it(
    postgres_admin: Engine,
) -> None:
    url = make_url(POSTGRES_URL).set(database="umevo_never_created_h1")
    with pytest.raises(DatabaseUnavailable) as refused:
        ensure_reachable(url.render_as_string(hide_password=False))
    message = str(refused.value)
    assert refused.value.missing_database
    assert message.startswith('the database "umevo_never_created_h1" does not exist on PostgreSQL')
    host, port = postgres_server()
    assert f"createdb -h {host} -p {port}" in message and "umevo_never_created_h1" in message
    assert "umevo db upgrade --create" in message


def test_create_database_creates_a_postgres_database_once(postgres_admin: Engine) -> None:
    name = "umevo_test_create_h1"
    url = make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)
    try:
        assert create_database(url) is True
        assert create_database(url) is False  # already there: nothing to do
        ensure_reachable(url)
    finally:
        with postgres_admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


def test_create_database_makes_the_folder_of_a_sqlite_file(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path / "a" / "b")
    assert create_database(url) is True
    assert (tmp_path / "a" / "b").is_dir()


def test_truncating_checkpoint_empties_the_write_ahead_log(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path)
    upgrade(url)
    storage = SqlStorage.from_url(url)
    try:
        storage.create_experiment({"name": "x"}, seed=1, name="x")
        wal = tmp_path / "umevo.sqlite-wal"
        assert wal.stat().st_size > 0
        storage.checkpoint(truncate=True)
        assert wal.stat().st_size == 0
        assert storage.list_experiments().total == 1
    finally:
        storage.close()
