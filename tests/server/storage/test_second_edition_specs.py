"""Migration 0011: a stored spec that lacks a field whose default the third-edition model
changed gets the second edition's value, so it keeps the model it was stored under."""

from __future__ import annotations

import json
from datetime import datetime

from sqlalchemy import text

from core.editions import second_edition_overrides
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from server.storage.codec import to_json
from server.storage.engine import create_engine_for
from server.storage.migrate import current_revision, head_revision, upgrade
from tests.core.evaluation.test_editions import SECOND_EDITION
from tests.server.storage.test_kernel_1_specs import stored_specs

QUARTET = ("B1.1", "B2.1", "B3.1", "B4.1")
#: What a hand-written spec stored before the third edition might hold: no charging,
#: task_credit or grazing_bias_max, so it meant the second edition's values.
PARTIAL = {
    "organiser": {"behaviours": list(QUARTET)},
    "evaluation": {"copies": 3, "steps": 1000, "battery_life_s": 6.0, "kernel": 2},
}


def insert_experiment(url: str, experiment_id: str, spec_text: str) -> None:
    """An experiments row as a database at 0006 (before 0010 and 0011) holds it (raw SQL:
    the models are newer)."""
    now = datetime(2030, 1, 1)
    engine = create_engine_for(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO experiments (id, name, spec, seed, status, created_at, "
                    "updated_at, current_generation) VALUES (:id, 'before-third-edition', "
                    ":spec, 0, 'completed', :now, :now, 0)"
                ),
                {"id": experiment_id, "spec": spec_text, "now": now},
            )
    finally:
        engine.dispose()


def test_a_partial_spec_stored_before_the_third_edition_keeps_the_second_editions_model(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0006")
    insert_experiment(empty_database_url, "exp-partial", to_json(PARTIAL, "spec"))

    upgrade(empty_database_url)

    assert current_revision(empty_database_url) == head_revision()
    stored = json.loads(stored_specs(empty_database_url)["exp-partial"])
    for section, fields in second_edition_overrides().items():
        for name, value in fields.items():
            assert stored[section][name] == value, f"{section}.{name}"
    spec = ExperimentSpec.model_validate(stored)
    genes = hand_coded_chromosome(genome_layout(spec.organiser))
    fitness = evaluate(spec, genes[None], 7).copy_fitness[0]
    assert [float(x).hex() for x in fitness] == list(SECOND_EDITION[QUARTET])


def test_full_dumps_explicit_values_and_odd_texts_are_left_as_they_are(
    empty_database_url: str,
) -> None:
    upgrade(empty_database_url, "0006")
    third = to_json(ExperimentSpec().model_dump(mode="json"), "spec")
    explicit = {"evaluation": {"charging": "while_moving"}, "behaviour": {"grazing_bias_max": 0.1}}
    inputs = {
        "exp-full": third,
        "exp-explicit": to_json(explicit, "spec"),
        "exp-odd": '{"behaviour": null}',
        "exp-list": "[1, 2]",
        "exp-text": "not json",
    }
    for experiment_id, spec_text in inputs.items():
        insert_experiment(empty_database_url, experiment_id, spec_text)

    upgrade(empty_database_url)

    after = stored_specs(empty_database_url)
    assert after["exp-full"] == third  # a full dump names every field: nothing to add
    assert json.loads(after["exp-explicit"]) == {
        "evaluation": {"charging": "while_moving", "task_credit": "own_motion"},
        "behaviour": {"grazing_bias_max": 0.1},  # the spec's own values win
    }
    assert after["exp-explicit"] == to_json(json.loads(after["exp-explicit"]), "spec")
    for odd in ("exp-odd", "exp-list", "exp-text"):
        assert after[odd] == inputs[odd]
