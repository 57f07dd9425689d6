"""The JSON messages: exact float64 round trips, deterministic job ids, refused bad jobs."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest
from pydantic import ValidationError

from core.evaluation.evaluate import evaluate
from server.execution.batch import run_job
from server.execution.messages import MAX_BATCH_ROWS, BatchResult, EvaluationJob
from tests.worker.support import GENERATION_SEED, chromosomes, make_job, tiny_spec

AWKWARD_FLOATS = [
    0.1 + 0.2,
    -0.0,
    5e-324,  # the smallest subnormal
    2.2250738585072014e-308,
    1.7976931348623157e308,
    np.nextafter(1.0, 2.0),
    -np.nextafter(0.0, 1.0),
    1 / 3,
    123456789.12345679,
]


def bits(values: object) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def awkward_job() -> EvaluationJob:
    spec = tiny_spec()
    rows = chromosomes(spec, 3, seed=5)
    rows[0, : len(AWKWARD_FLOATS)] = AWKWARD_FLOATS
    return make_job(spec, rows)


@pytest.mark.parametrize("codec", ["pydantic", "json"])
def test_job_round_trip_is_bit_exact(codec: str) -> None:
    job = awkward_job()
    if codec == "pydantic":
        back = EvaluationJob.model_validate_json(job.model_dump_json())
    else:
        back = EvaluationJob.model_validate(json.loads(json.dumps(job.model_dump(mode="json"))))
    assert back == job
    np.testing.assert_array_equal(bits(back.chromosome_array()), bits(job.chromosome_array()))


def test_build_copies_the_array_exactly() -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 4)
    job = make_job(spec, rows)
    np.testing.assert_array_equal(bits(job.chromosome_array()), bits(rows))


def test_result_round_trip_is_bit_exact() -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 4)
    direct = evaluate(spec, rows, GENERATION_SEED)
    raw = run_job(make_job(spec, rows).model_dump(mode="json"), "test")
    back = BatchResult.model_validate(json.loads(json.dumps(raw)))
    assert back.fitness().any(), "the tiny spec should earn some fitness"
    np.testing.assert_array_equal(bits(back.fitness()), bits(direct.fitness))
    np.testing.assert_array_equal(bits(back.columns().copy_fitness), bits(direct.copy_fitness))
    np.testing.assert_array_equal(
        bits(back.columns().behaviour_share), bits(direct.behaviour_share)
    )


def test_job_id_is_deterministic_and_names_the_attempt() -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 2)
    first = make_job(spec, rows, experiment_id="exp-a", generation=3, batch=2, attempt=1)
    again = make_job(spec, rows, experiment_id="exp-a", generation=3, batch=2, attempt=1)
    retry = make_job(spec, rows, experiment_id="exp-a", generation=3, batch=2, attempt=2)
    assert first.job_id() == again.job_id() == "umevo-exp-a-g3-b2-a1"
    assert retry.job_id() == "umevo-exp-a-g3-b2-a2"


def _wire(values: list[float], shape: tuple[int, int]) -> dict[str, object]:
    """The wire form of chromosomes: any shape, any float64 values (unchecked here)."""
    data = base64.b64encode(np.asarray(values, dtype="<f8").tobytes()).decode("ascii")
    return {"shape": list(shape), "data": data}


def _job_dict(**changes: object) -> dict[str, object]:
    """A valid job's JSON with `changes` applied (the base is valid: see the test below)."""
    spec = tiny_spec()
    data = make_job(spec, chromosomes(spec, 2), experiment_id="exp-a").model_dump(mode="json")
    data.update(changes)
    return data


def test_the_unchanged_job_dict_is_valid() -> None:
    # Each refusal below must come from its one change, not from a broken base.
    assert EvaluationJob.model_validate(_job_dict()).experiment_id == "exp-a"


@pytest.mark.parametrize(
    "changes",
    [
        pytest.param({"extra": 1}, id="unknown field"),
        pytest.param({"generation": -1}, id="negative generation"),
        pytest.param({"attempt": 0}, id="attempt zero"),
        pytest.param({"first_index": -3}, id="negative first_index"),
        pytest.param({"experiment_id": ""}, id="empty experiment id"),
        pytest.param({"experiment_id": "exp a*"}, id="experiment id unsafe in a Redis key"),
        pytest.param({"experiment_id": "e" * 65}, id="experiment id too long"),
        pytest.param({"generation_seed": 2**63}, id="seed too large"),
        pytest.param({"chromosomes": _wire([], (0, 2))}, id="no chromosomes"),
        pytest.param({"chromosomes": _wire([0.1, 0.2, 0.3], (2, 2))}, id="ragged chromosomes"),
        pytest.param({"chromosomes": _wire([float("nan"), 0.0], (1, 2))}, id="NaN gene"),
        pytest.param({"chromosomes": _wire([float("inf"), 0.0], (1, 2))}, id="infinite gene"),
        pytest.param(
            {"chromosomes": _wire([0.0] * (MAX_BATCH_ROWS + 1), (MAX_BATCH_ROWS + 1, 1))},
            id="too many rows",
        ),
        pytest.param(
            {"chromosomes": _wire([0.0] * 1001 * 2000, (2000, 1001))}, id="too many genes in all"
        ),
        pytest.param(
            {"chromosomes": [[0.5, -0.5], [0.25, 0.0]]}, id="a bare list, not the wire form"
        ),
        pytest.param({"chromosomes": {"shape": [1, 2], "data": "not base64!"}}, id="bad base64"),
    ],
)
def test_job_refuses_malformed_fields(changes: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        EvaluationJob.model_validate(_job_dict(**changes))


@pytest.mark.parametrize(
    "field",
    [("evaluation", "charging"), ("behaviour", "drunkard_clock"), ("ga", "mutation")],
    ids=lambda f: ".".join(f),
)
def test_job_whose_spec_lacks_a_field_is_refused_not_reinterpreted(field: tuple[str, str]) -> None:
    # A job queued by an older coordinator lacks the fields added since (evaluation.charging
    # before the second-edition model, migration 0004); evaluating it would use today's
    # defaults. Any missing field is refused, not only the ones of that change.
    spec = tiny_spec()
    current = make_job(spec, chromosomes(spec, 2)).model_dump(mode="json")
    assert run_job(current, "test")["arrays"]["rows"] == 2, "the complete job is evaluated"
    section, name = field
    del current["spec"][section][name]
    with pytest.raises(ValueError, match=rf"lacks {section}\.{name}: it was built by an older"):
        run_job(current, "test")
