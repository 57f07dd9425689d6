"""Migration 0004: experiments stored before the second-edition model keep the first edition's
model, so their stored chromosomes still replay to their stored fitness exactly."""

from __future__ import annotations

import json
from datetime import datetime
from functools import cache
from typing import Any

import numpy as np
import pytest
from alembic import command
from sqlalchemy import text

from core.editions import (
    first_edition,
    first_edition_overrides,
    merge_overrides,
    second_edition_overrides,
)
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from server.storage import Conflict, SqlStorage
from server.storage.codec import to_json
from server.storage.engine import create_engine_for
from server.storage.migrate import (
    alembic_config,
    current_revision,
    head_revision,
    migration_connection,
    upgrade,
)
from tests.core.evaluation.test_editions import FIRST_EDITION

QUARTET = ("B1.1", "B2.1", "B3.1", "B4.1")
GENERATION_SEED = 7
#: The spec the user submitted; test_editions evaluated its hand-coded organiser on main
#: before the second-edition model (the FIRST_EDITION copy fitness).
#: Its fields are merged onto the second edition's model, the defaults of that day (the third
#: edition's defaults came later; a dump of the day names grazing_bias_max, 0.05).
USER_SPEC: dict[str, Any] = merge_overrides(
    second_edition_overrides(),
    {
        "name": "before-second-edition",
        "seed": 11,
        "organiser": {"behaviours": list(QUARTET)},
        "evaluation": {"copies": 3, "steps": 1000, "battery_life_s": 6.0},
    },
)
NEW_FIELDS = {
    "evaluation": ("charging", "task_credit", "kernel"),  # kernel: newer still (0009)
    "behaviour": ("drunkard_clock",),
}


def kernel_1(spec: ExperimentSpec) -> ExperimentSpec:
    """The spec on kernel 1, which every experiment stored before 0009 ran on."""
    data = merge_overrides(spec.model_dump(mode="json"), {"evaluation": {"kernel": 1}})
    return ExperimentSpec.model_validate(data)


def pre_change_dump() -> dict[str, Any]:
    """USER_SPEC as the server stored it before the second-edition model: the full
    model_dump of its day, without the fields that did not exist, and the run times of 1-4 s
    that were then the defaults."""
    dump = ExperimentSpec.model_validate(USER_SPEC).model_dump(mode="json")
    for section, names in NEW_FIELDS.items():
        for name in names:
            del dump[section][name]
    dump["behaviour"] |= {"drunkard_run_min_s": 1.0, "drunkard_run_max_s": 4.0}
    return dump


@cache
def hand_coded() -> np.ndarray:
    spec = ExperimentSpec.model_validate(USER_SPEC)
    return hand_coded_chromosome(genome_layout(spec.organiser)).astype(np.float64)


@cache
def stored_fitness() -> float:
    """The fitness the first edition gave the hand-coded organiser (what the database holds),
    computed with the first-edition overrides, checked against the old model's copy fitness."""
    spec = kernel_1(first_edition(ExperimentSpec.model_validate(USER_SPEC)))
    result = evaluate(spec, hand_coded()[None], GENERATION_SEED)
    assert [float(x).hex() for x in result.copy_fitness[0]] == list(FIRST_EDITION[QUARTET])
    return float(result.fitness[0])


def insert_0003_experiment(url: str, experiment_id: str, spec_text: str) -> None:
    """An experiment with one complete generation holding the hand-coded organiser, as a
    0003 database holds it (raw SQL: the models describe the newest schema)."""
    now = datetime(2030, 1, 1)
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO experiments (id, name, spec, seed, status, created_at, "
                    "updated_at, current_generation) VALUES (:id, :name, :spec, 11, "
                    "'completed', :now, :now, 1)"
                ),
                {"id": experiment_id, "name": USER_SPEC["name"], "spec": spec_text, "now": now},
            )
            connection.execute(
                text(
                    "INSERT INTO generations (experiment_id, generation, seed, status, size, "
                    "evaluations, started_at) VALUES (:id, 0, :seed, 'complete', 1, 1, :now)"
                ),
                {"id": experiment_id, "seed": GENERATION_SEED, "now": now},
            )
            connection.execute(
                text(
                    'INSERT INTO individuals (experiment_id, generation, "index", chromosome,'
                    " fitness) VALUES (:id, 0, 0, :chromosome, :fitness)"
                ),
                {
                    "id": experiment_id,
                    "chromosome": hand_coded().astype("<f8").tobytes(),
                    "fitness": stored_fitness(),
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


def replayed_fitness(storage: SqlStorage, experiment_id: str) -> tuple[float, float]:
    """(stored, replayed) fitness of individual 0 of generation 0, as the coordinator and the
    API's replay read them: the stored spec validated, the generation's stored seed."""
    spec = ExperimentSpec.model_validate(storage.get_experiment(experiment_id).spec)
    generation = storage.get_generation(experiment_id, 0)
    chromosome = storage.get_chromosomes(experiment_id, 0)[0]
    stored = float(storage.get_fitness(experiment_id, 0)[0])
    return stored, float(evaluate(spec, chromosome[None], generation.seed).fitness[0])


def test_a_pre_change_spec_without_the_migration_would_replay_under_the_new_model() -> None:
    # The bug 0004 fixes: the old spec reloads under today's defaults (the third edition's).
    spec = ExperimentSpec.model_validate(pre_change_dump())
    assert spec.evaluation.charging == "at_rest_no_drain"
    replayed = evaluate(spec, hand_coded()[None], GENERATION_SEED).fitness[0]
    assert float(replayed) != stored_fitness()


def test_a_migrated_pre_change_experiment_replays_its_stored_fitness_exactly(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0003")
    insert_0003_experiment(empty_database_url, "exp-old", to_json(pre_change_dump(), "spec"))

    upgrade(empty_database_url)

    assert current_revision(empty_database_url) == head_revision()
    storage = SqlStorage.from_url(empty_database_url)
    try:
        stored, replayed = replayed_fitness(storage, "exp-old")
        record = storage.get_experiment("exp-old")
    finally:
        storage.close()
    assert replayed == stored == stored_fitness()
    migrated: Any = record.spec
    for section, fields in first_edition_overrides().items():
        for name, value in fields.items():
            assert migrated[section][name] == value, f"{section}.{name}"


def test_the_migrated_spec_is_the_full_first_edition_spec_so_a_retry_is_the_same_experiment(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0003")
    insert_0003_experiment(empty_database_url, "exp-old", to_json(pre_change_dump(), "spec"))
    upgrade(empty_database_url)
    first = kernel_1(first_edition(ExperimentSpec.model_validate(USER_SPEC)))
    second = kernel_1(ExperimentSpec.model_validate(USER_SPEC))

    assert stored_specs(empty_database_url)["exp-old"] == to_json(
        first.model_dump(mode="json"), "spec"
    )
    storage = SqlStorage.from_url(empty_database_url)
    try:
        # An idempotent resubmission of the first-edition spec finds the stored experiment...
        same = storage.create_experiment(
            first.model_dump(mode="json"), first.seed, first.name, experiment_id="exp-old"
        )
        assert same.spec == first.model_dump(mode="json")
        # ...and the same key with the second edition's spec is refused, not silently reused.
        with pytest.raises(Conflict, match="different spec"):
            storage.create_experiment(
                second.model_dump(mode="json"), second.seed, second.name, experiment_id="exp-old"
            )
    finally:
        storage.close()


def test_only_the_missing_fields_are_filled_and_newer_specs_are_left_alone(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0003")
    partial = {"behaviour": {"drunkard_run_min_s": 1.5}, "evaluation": {"copies": 2}}
    second_edition = to_json(ExperimentSpec().model_dump(mode="json"), "spec")
    inputs = {
        "exp-partial": to_json(partial, "spec"),
        "exp-empty": "{}",
        "exp-new": second_edition,
        "exp-odd": '{"evaluation": null}',
    }
    for experiment_id, spec_text in inputs.items():
        insert_0003_experiment(empty_database_url, experiment_id, spec_text)

    upgrade(empty_database_url)

    after = stored_specs(empty_database_url)
    assert json.loads(after["exp-partial"]) == {
        "behaviour": {
            "drunkard_clock": "per_activation",
            "drunkard_run_min_s": 1.5,  # set by the user: kept
            "drunkard_run_max_s": 4.0,
            "grazing_bias_max": 0.05,  # 0011: the second edition's, which 0004 left implicit
        },
        # 0009 then names the kernel it ran on
        "evaluation": {
            "copies": 2,
            "charging": "while_moving",
            "task_credit": "path",
            "kernel": 1,
        },
    }
    assert after["exp-partial"] == to_json(json.loads(after["exp-partial"]), "spec")
    assert json.loads(after["exp-empty"]) == merge_overrides(
        first_edition_overrides(), {"evaluation": {"kernel": 1}}
    )
    assert after["exp-new"] == second_edition  # written since the change: already complete
    assert after["exp-odd"] == inputs["exp-odd"]  # not a spec of sections: not guessed at


def test_downgrade_keeps_the_explicit_first_edition_fields(empty_database_url: str) -> None:
    upgrade(empty_database_url, "0003")
    insert_0003_experiment(empty_database_url, "exp-old", to_json(pre_change_dump(), "spec"))
    upgrade(empty_database_url)
    migrated = stored_specs(empty_database_url)

    config = alembic_config(empty_database_url)
    with migration_connection(empty_database_url) as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "0003")

    assert current_revision(empty_database_url) == "0003"
    assert stored_specs(empty_database_url) == migrated
