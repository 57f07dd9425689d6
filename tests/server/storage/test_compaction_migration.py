"""Migration 0005 moves every individual stored before it into the compact tables: each
chromosome, fitness and result reads back bit for bit, and a downgrade rebuilds the rows."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pytest
from alembic import command
from sqlalchemy import text

from server.storage import SqlStorage
from server.storage.engine import create_engine_for
from server.storage.migrate import alembic_config, migration_connection, upgrade

GENES = 23
SIZE = 9


def _old_individuals() -> list[list[dict[str, Any]]]:
    """Three generations as a GA leaves them (later ones copy most genes from the one
    before), with awkward floats, unevaluated individuals and results of several writes."""
    rng = np.random.default_rng(5)
    first = rng.normal(size=(SIZE, GENES))
    first[0, :3] = [-0.0, 5e-324, np.finfo(float).max]  # sign of zero, subnormal, largest
    populations = [first]
    for _ in range(2):
        parents = populations[-1]
        children = parents[rng.integers(0, SIZE, SIZE)].copy()
        cut = rng.integers(1, GENES, SIZE)
        other = parents[rng.integers(0, SIZE, SIZE)]
        for i, c in enumerate(cut):
            children[i, c:] = other[i, c:]
        children[rng.random(children.shape) < 0.05] += 0.125
        populations.append(children)
    start = datetime(2030, 1, 1, tzinfo=UTC)
    generations = []
    for g, chromosomes in enumerate(populations):
        rows = []
        for i, chromosome in enumerate(chromosomes):
            evaluated = not (g == 2 and i >= 6)  # generation 2 is still evaluating
            worker = None if i == 0 else f"host-{i % 2}:1"
            rows.append(
                {
                    "g": g,
                    "i": i,
                    "chromosome": np.ascontiguousarray(chromosome, "<f8").tobytes(),
                    "fitness": float(rng.gamma(2.0)) if evaluated else None,
                    "copy_fitness": (
                        np.ascontiguousarray(rng.normal(size=5), "<f8").tobytes()
                        if evaluated and i != 3
                        else None
                    ),
                    "termination": (
                        json.dumps({"reason": ["moving", "survived"], "step": [17, -1]})
                        if evaluated
                        else None
                    ),
                    "behaviour_share": json.dumps({"B1.1": 0.75, "B2.1": 0.25})
                    if evaluated and i != 4
                    else None,
                    "evaluated_at": start + timedelta(seconds=g * 10 + i % 2)
                    if evaluated
                    else None,
                    "worker": worker if evaluated else None,
                }
            )
        generations.append(rows)
    return generations


def _insert_0004(url: str, generations: list[list[dict[str, Any]]]) -> None:
    now = datetime(2030, 1, 1, tzinfo=UTC)
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO experiments (id, name, spec, seed, status, created_at, "
                    "updated_at, current_generation) VALUES ('exp-old', 'old', '{}', 1, "
                    "'running', :now, :now, 2)"
                ),
                {"now": now},
            )
            for g, rows in enumerate(generations):
                evaluated = sum(r["fitness"] is not None for r in rows)
                connection.execute(
                    text(
                        "INSERT INTO generations (experiment_id, generation, seed, status, size, "
                        "evaluations, started_at) VALUES ('exp-old', :g, :g, :status, :size, "
                        ":evaluations, :now)"
                    ),
                    {
                        "g": g,
                        "status": "complete" if evaluated == SIZE else "evaluating",
                        "size": SIZE,
                        "evaluations": evaluated,
                        "now": now,
                    },
                )
                connection.execute(
                    text(
                        'INSERT INTO individuals (experiment_id, generation, "index", '
                        "chromosome, fitness, copy_fitness, termination, behaviour_share, "
                        "evaluated_at, worker) VALUES ('exp-old', :g, :i, :chromosome, "
                        ":fitness, :copy_fitness, :termination, :behaviour_share, "
                        ":evaluated_at, :worker)"
                    ),
                    rows,
                )
    finally:
        engine.dispose()


def _raw_individuals(url: str) -> list[tuple[Any, ...]]:
    engine = create_engine_for(url)
    try:
        with engine.connect() as connection:
            return [
                tuple(row)
                for row in connection.execute(
                    text(
                        'SELECT generation, "index", chromosome, fitness, copy_fitness, '
                        "termination, behaviour_share, evaluated_at, worker FROM individuals"
                        ' ORDER BY generation, "index"'
                    )
                )
            ]
    finally:
        engine.dispose()


@pytest.fixture
def old(empty_database_url: str) -> list[list[dict[str, Any]]]:
    """The individuals stored in ``empty_database_url``, migrated to 0004 (before 0005)."""
    individuals = _old_individuals()
    upgrade(empty_database_url, "0004")
    _insert_0004(empty_database_url, individuals)
    return individuals


def test_individuals_stored_before_compaction_read_back_bit_for_bit(
    empty_database_url: str, old: list[list[dict[str, Any]]]
) -> None:
    upgrade(empty_database_url)

    storage = SqlStorage.from_url(empty_database_url)
    try:
        for g, rows in enumerate(old):
            chromosomes = storage.get_chromosomes("exp-old", g)
            assert chromosomes.tobytes() == b"".join(r["chromosome"] for r in rows)
            fitness = storage.get_fitness("exp-old", g)
            for row, stored in zip(rows, storage.get_individuals("exp-old", g), strict=True):
                assert stored.chromosome.tobytes() == row["chromosome"]
                assert stored.fitness == row["fitness"]
                assert (fitness[row["i"]] == row["fitness"]) or row["fitness"] is None
                copies = None if stored.copy_fitness is None else stored.copy_fitness.tobytes()
                assert copies == row["copy_fitness"]
                assert stored.termination == (
                    None if row["termination"] is None else json.loads(row["termination"])
                )
                assert stored.behaviour_share == (
                    None if row["behaviour_share"] is None else json.loads(row["behaviour_share"])
                )
                assert stored.evaluated_at == row["evaluated_at"]
                assert stored.worker == row["worker"]
        unevaluated = storage.get_individuals("exp-old", 2, only_unevaluated=True)
        assert [ind.index for ind in unevaluated] == [6, 7, 8]
    finally:
        storage.close()


@pytest.mark.usefixtures("old")
def test_generations_after_the_first_are_stored_against_the_one_before(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url)
    engine = create_engine_for(empty_database_url)
    try:
        with engine.connect() as connection:
            rows = connection.execute(
                text("SELECT generation, reference, data FROM populations ORDER BY generation")
            ).all()
    finally:
        engine.dispose()
    assert [(r.generation, r.reference) for r in rows] == [(0, None), (1, 0), (2, 1)]
    raw = SIZE * GENES * 8
    assert all(len(r.data) < raw / 2 for r in rows[1:])  # most genes come from the parents


@pytest.mark.usefixtures("old")
def test_a_downgrade_rebuilds_the_individuals_exactly(empty_database_url: str) -> None:
    before = _raw_individuals(empty_database_url)
    upgrade(empty_database_url)

    config = alembic_config(empty_database_url)
    with migration_connection(empty_database_url) as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "0004")

    after = _raw_individuals(empty_database_url)
    assert len(after) == len(before) == 3 * SIZE
    assert after == before
