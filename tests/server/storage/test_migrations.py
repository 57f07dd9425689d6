"""The schema lives in Alembic migrations; they must agree with the models on every backend."""

from __future__ import annotations

import re
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from server.storage import QUANTILE_LEVELS, MigrationError, SqlStorage
from server.storage.engine import create_engine_for
from server.storage.migrate import current_revision, head_revision, migrations_dir, upgrade
from server.storage.models import Base
from tests.serving import REPO

TABLES = {
    "experiments",
    "generations",
    "populations",
    "result_chunks",
    "evaluation_tasks",
    "rejected_results",
    "quarantined_workers",
}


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


def _insert_0001_experiment(url: str, fitness: list[list[float | None]]) -> None:
    """An experiment as a 0001 database holds it: generation g has fitness[g], complete unless
    a fitness is missing (raw SQL: the models describe the newest schema)."""
    now = datetime(2030, 1, 1)
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO experiments (id, name, spec, seed, status, created_at, "
                    "updated_at, current_generation) VALUES ('exp-old', 'old', '{}', 1, "
                    "'running', :now, :now, :done)"
                ),
                {"now": now, "done": sum(None not in f for f in fitness)},
            )
            for g, values in enumerate(fitness):
                status = "evaluating" if None in values else "complete"
                connection.execute(
                    text(
                        "INSERT INTO generations (experiment_id, generation, seed, status, size, "
                        "evaluations, started_at) VALUES ('exp-old', :g, :g, :status, :size, "
                        ":size, :now)"
                    ),
                    {"g": g, "status": status, "size": len(values), "now": now},
                )
                connection.execute(
                    text(
                        'INSERT INTO individuals (experiment_id, generation, "index", chromosome,'
                        " fitness) VALUES ('exp-old', :g, :i, :chromosome, :fitness)"
                    ),
                    [
                        {"g": g, "i": i, "chromosome": bytes(16), "fitness": f}
                        for i, f in enumerate(values)
                    ],
                )
    finally:
        engine.dispose()


def test_upgrade_from_0001_fills_the_quantiles_of_complete_generations(
    empty_database_url: str,
) -> None:
    rng = np.random.default_rng(2)
    fitness: list[list[float | None]] = [rng.gamma(2.0, 1.0, 7).tolist() for _ in range(3)]
    fitness.append([1.0, None, 2.0])  # still evaluating: no quantiles yet
    upgrade(empty_database_url, "0001")
    _insert_0001_experiment(empty_database_url, fitness)

    upgrade(empty_database_url)

    storage = SqlStorage.from_url(empty_database_url)
    try:
        history = storage.generation_history("exp-old")
    finally:
        storage.close()
    for g in range(3):
        expected = np.quantile(np.array(fitness[g]), QUANTILE_LEVELS).tolist()
        assert history[g].quantiles == tuple(expected)
    assert history[3].quantiles is None


def test_docs_name_the_next_free_revision_id_for_a_new_migration() -> None:
    # STORAGE.md told to autogenerate --rev-id 0003 after 0003 existed: a copied command
    # would have made a second 0003.
    # Revision ids are handed out by task, so the head need not be the highest: the next free
    # one is above every id taken.
    text = (REPO / "docs" / "STORAGE.md").read_text()
    documented = re.findall(r"--rev-id (\d{4})", text)
    taken = [int(p.name[:4]) for p in (REPO / "migrations" / "versions").glob("[0-9]*.py")]
    assert documented == [f"{max(taken) + 1:04d}"]


def test_upgrade_to_0007_carries_every_rejected_result_with_its_kind_and_counts_new_ones_apart(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0004")
    _insert_0001_experiment(empty_database_url, [[1.0, 2.0]])
    old = [
        (0, 0, 1, "verification failed: individual 0: the result claims 75.0", "mallory:1"),
        (0, 1, 0, "quarantined worker 'mallory:1': refused unchecked", "mallory:1"),
        (0, 1, 1, "fitness is NaN", None),
    ]
    engine = create_engine_for(empty_database_url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO rejected_results (experiment_id, generation, batch, attempt, "
                    "reason, worker, created_at) VALUES ('exp-old', :g, :b, :a, :reason, "
                    ":worker, :at)"
                ),
                [
                    {"g": g, "b": b, "a": a, "reason": reason, "worker": worker, "at": at}
                    for (g, b, a, reason, worker), at in zip(
                        old, [datetime(2030, 1, 1, 0, 0, s) for s in (1, 2, 3)], strict=True
                    )
                ],
            )
    finally:
        engine.dispose()

    upgrade(empty_database_url)

    storage = SqlStorage.from_url(empty_database_url)
    try:
        carried = storage.rejected_results("exp-old")
        assert [(r.batch, r.attempt, r.reason, r.worker) for r in reversed(carried)] == [
            (b, a, reason, worker) for _, b, a, reason, worker in old
        ]
        assert [r.kind for r in reversed(carried)] == ["verification", "quarantined", "invalid"]
        # The same batch and attempt again, as a forgery under another name: a row of its own.
        storage.record_rejected("exp-old", 0, 0, "quarantined worker 'eve'", worker="eve")
        assert storage.count_rejected("exp-old") == 4
        assert storage.count_rejected_by_kind("exp-old") == {
            "verification": 1,
            "quarantined": 2,
            "invalid": 1,
        }
    finally:
        storage.close()
