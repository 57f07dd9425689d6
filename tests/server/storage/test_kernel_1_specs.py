"""Migration 0009: experiments stored before `evaluation.kernel` keep kernel 1, so their
stored chromosomes replay to their stored fitness exactly."""

from __future__ import annotations

import json
from datetime import datetime
from typing import Any

import numpy as np
from alembic import command
from sqlalchemy import text

from core.evaluation.evaluate import evaluate
from core.spec import ExperimentSpec
from server.storage import SqlStorage
from server.storage.codec import to_json
from server.storage.engine import create_engine_for
from server.storage.migrate import (
    alembic_config,
    current_revision,
    head_revision,
    migration_connection,
    upgrade,
)
from tests.core.evaluation.kernel1_fixture import FIXTURE

CASE = "first_edition"  # stored before kernel 2, and before the second edition's defaults


def stored_case() -> dict[str, Any]:
    case: dict[str, Any] = json.loads(FIXTURE.read_text())["cases"][CASE]
    return case


def insert_0004_experiment(url: str, experiment_id: str, spec_text: str) -> None:
    """An experiment with one complete generation of the fixture's chromosomes and their
    stored fitness, as a database at 0004 holds it (raw SQL: the models are the newest)."""
    case = stored_case()
    now = datetime(2030, 1, 1)
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO experiments (id, name, spec, seed, status, created_at, "
                    "updated_at, current_generation) VALUES (:id, 'before-kernel-2', :spec, 0, "
                    "'completed', :now, :now, 1)"
                ),
                {"id": experiment_id, "spec": spec_text, "now": now},
            )
            genes = [[float.fromhex(v) for v in row] for row in case["chromosomes"]]
            connection.execute(
                text(
                    "INSERT INTO generations (experiment_id, generation, seed, status, size, "
                    "evaluations, started_at) VALUES (:id, 0, :seed, 'complete', :size, :size,"
                    " :now)"
                ),
                {
                    "id": experiment_id,
                    "seed": case["generation_seed"],
                    "size": len(genes),
                    "now": now,
                },
            )
            for index, chromosome in enumerate(genes):
                connection.execute(
                    text(
                        'INSERT INTO individuals (experiment_id, generation, "index", '
                        "chromosome, fitness) VALUES (:id, 0, :index, :chromosome, :fitness)"
                    ),
                    {
                        "id": experiment_id,
                        "index": index,
                        "chromosome": np.asarray(chromosome, dtype="<f8").tobytes(),
                        "fitness": float.fromhex(case["fitness"][index]),
                    },
                )
    finally:
        engine.dispose()


def stored_specs(url: str) -> dict[str, str]:
    engine = create_engine_for(url)
    try:
        with engine.connect() as connection:
            rows = connection.execute(text("SELECT id, spec FROM experiments")).all()
    finally:
        engine.dispose()
    return {experiment_id: spec for experiment_id, spec in rows}


def test_a_migrated_pre_kernel_2_experiment_replays_every_stored_fitness_exactly(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0004")
    insert_0004_experiment(empty_database_url, "exp-old", to_json(stored_case()["spec"], "spec"))

    upgrade(empty_database_url)

    assert current_revision(empty_database_url) == head_revision()
    storage = SqlStorage.from_url(empty_database_url)
    try:
        spec = ExperimentSpec.model_validate(storage.get_experiment("exp-old").spec)
        generation = storage.get_generation("exp-old", 0)
        genes = storage.get_chromosomes("exp-old", 0)
        stored = storage.get_fitness("exp-old", 0)
    finally:
        storage.close()
    assert spec.evaluation.kernel == 1
    replayed = evaluate(spec, genes, generation.seed).fitness
    assert replayed.tobytes() == np.asarray(stored, dtype=np.float64).tobytes()


def test_only_specs_without_a_kernel_are_marked_and_odd_texts_are_left_alone(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0004")
    kernel_2 = to_json(ExperimentSpec().model_dump(mode="json"), "spec")
    inputs = {
        "exp-old": to_json(stored_case()["spec"], "spec"),
        "exp-empty": "{}",
        "exp-new": kernel_2,
        "exp-odd": '{"evaluation": null}',
        "exp-list": "[1, 2]",
    }
    for experiment_id, spec_text in inputs.items():
        insert_0004_experiment(empty_database_url, experiment_id, spec_text)

    upgrade(empty_database_url)

    after = stored_specs(empty_database_url)
    old = json.loads(after["exp-old"])
    assert old["evaluation"]["kernel"] == 1
    assert {k: v for k, v in old["evaluation"].items() if k != "kernel"} == stored_case()["spec"][
        "evaluation"
    ]
    assert after["exp-old"] == to_json(old, "spec")  # canonical text
    assert json.loads(after["exp-empty"]) == {
        "evaluation": {"kernel": 1, "charging": "at_rest", "task_credit": "own_motion"},
        "behaviour": {"grazing_bias_max": 0.05},  # 0011: the second edition's values
    }
    assert after["exp-new"] == kernel_2  # names kernel 2 already: kept
    assert after["exp-odd"] == inputs["exp-odd"]
    assert after["exp-list"] == inputs["exp-list"]


def test_downgrade_keeps_the_explicit_kernel(empty_database_url: str) -> None:
    upgrade(empty_database_url, "0004")
    insert_0004_experiment(empty_database_url, "exp-old", to_json(stored_case()["spec"], "spec"))
    upgrade(empty_database_url)
    migrated = stored_specs(empty_database_url)

    config = alembic_config(empty_database_url)
    with migration_connection(empty_database_url) as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "0007")

    assert current_revision(empty_database_url) == "0007"
    assert stored_specs(empty_database_url) == migrated
