"""The schema lives in Alembic migrations; they must agree with the models on every backend."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from server.storage import MigrationError
from server.storage.engine import create_engine_for
from server.storage.migrate import current_revision, head_revision, migrations_dir, upgrade
from server.storage.models import Base

TABLES = {"experiments", "generations", "individuals", "evaluation_tasks", "rejected_results"}


def test_migrated_schema_matches_models(database_url: str) -> None:
    engine = create_engine_for(database_url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            diff = compare_metadata(context, Base.metadata)
    finally:
        engine.dispose()
    assert diff == []


def test_upgrade_from_an_empty_database_twice_is_idempotent(empty_database_url: str) -> None:
    assert current_revision(empty_database_url) is None

    upgrade(empty_database_url)
    assert current_revision(empty_database_url) == head_revision()
    upgrade(empty_database_url)
    assert current_revision(empty_database_url) == head_revision()

    engine = create_engine_for(empty_database_url)
    try:
        inspector = inspect(engine)
        assert set(inspector.get_table_names()) >= TABLES
        indexes = {ix["name"] for ix in inspector.get_indexes("evaluation_tasks")}
        assert "ix_evaluation_tasks_state_deadline" in indexes
        indexes = {ix["name"] for ix in inspector.get_indexes("experiments")}
        assert "ix_experiments_status_created_at" in indexes
    finally:
        engine.dispose()


def test_migrations_are_found_from_the_package_and_a_bad_override_is_explained(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    assert (migrations_dir() / "versions").is_dir()
    monkeypatch.setenv("UMEVO_MIGRATIONS_DIR", str(tmp_path))
    with pytest.raises(MigrationError, match="UMEVO_MIGRATIONS_DIR"):
        migrations_dir()
