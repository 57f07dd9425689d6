"""`validate_result` accepts what `run_job` produces and refuses every way a worker can lie."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from typing import Any

import pytest

from server.execution import validate
from server.execution.batch import run_job
from server.execution.errors import InvalidResult
from server.execution.messages import BatchFailure, EvaluationJob
from server.execution.validate import Expectation, claimed_job_id, validate_result
from tests.worker.support import chromosomes, list_form, make_job, tiny_spec

Raw = dict[str, Any]


@pytest.fixture(scope="module")
def job() -> EvaluationJob:
    spec = tiny_spec()
    return make_job(
        spec, chromosomes(spec, 4), experiment_id="exp-v", generation=2, batch=1, first_index=4
    )


@pytest.fixture(scope="module")
def good(job: EvaluationJob) -> Raw:
    # The list form of earlier workers, still accepted: its checks, one individual at a time
    # (the arrays workers send now: tests/server/execution/test_result_arrays.py).
    return list_form(run_job(job.model_dump(mode="json"), "host:1"))


def test_accepts_a_real_result(job: EvaluationJob, good: Raw) -> None:
    result = validate_result(job, copy.deepcopy(good))
    assert [r.index for r in result.results] == [4, 5, 6, 7]
    assert result.worker == "host:1"


@pytest.mark.parametrize("form", ["str", "bytes"])
def test_accepts_json_text(job: EvaluationJob, good: Raw, form: str) -> None:
    text = json.dumps(good)
    result = validate_result(job, text if form == "str" else text.encode())
    assert result.model_dump(mode="json", exclude_none=True) == good


def test_accepts_a_late_result_of_an_earlier_attempt(job: EvaluationJob, good: Raw) -> None:
    retry = job.model_copy(update={"attempt": 3})
    assert validate_result(retry, copy.deepcopy(good)).attempt == 1


def test_checks_the_min_fitness_measure() -> None:
    spec = tiny_spec(fitness_measure="min")
    min_job = make_job(spec, chromosomes(spec, 8))
    raw = list_form(run_job(min_job.model_dump(mode="json"), "host:1"))
    validate_result(min_job, copy.deepcopy(raw))
    # An individual whose copies earned something, so that its sum differs from its min.
    earning = [r for r in raw["results"] if min(r["copy_fitness"]) != sum(r["copy_fitness"])]
    assert earning, "the tiny spec should give some individual copies that earn fitness"
    earning[0]["fitness"] = sum(earning[0]["copy_fitness"])
    with pytest.raises(InvalidResult, match="not the min"):
        validate_result(min_job, raw)


def _individual(raw: Raw, i: int = 1) -> Raw:
    individual: Raw = raw["results"][i]
    return individual


def _set(path: str, value: object) -> Callable[[Raw], object]:
    """Set raw[...] along a dotted path (integers index lists)."""

    def mutate(raw: Raw) -> object:
        *parents, last = [int(p) if p.isdigit() else p for p in path.split(".")]
        node: Any = raw
        for p in parents:
            node = node[p]
        node[last] = value
        return raw

    return mutate


def _apply(fn: Callable[[Raw], None]) -> Callable[[Raw], object]:
    def mutate(raw: Raw) -> object:
        fn(raw)
        return raw

    return mutate


def _negative_copies(raw: Raw) -> None:
    r = _individual(raw)
    r["copy_fitness"] = [-1.0, -1.0]
    r["fitness"] = -2.0


def _shift_indices(raw: Raw) -> None:
    for r in raw["results"]:
        r["index"] += 1


def _swap_first_two(raw: Raw) -> None:
    results = raw["results"]
    results[0], results[1] = results[1], results[0]


def _duplicate_index(raw: Raw) -> None:
    raw["results"][2]["index"] = raw["results"][1]["index"]


def _one_more_copy(raw: Raw) -> None:
    r = _individual(raw)
    r["copy_fitness"] = [*r["copy_fitness"], 0.0]


def _drop_a_copy(raw: Raw) -> None:
    r = _individual(raw)
    r["copy_fitness"] = r["copy_fitness"][:1]
    r["fitness"] = r["copy_fitness"][0]


def _running_with_a_step(raw: Raw) -> None:
    r = _individual(raw)
    r["termination"] = ["running", "running"]
    r["termination_step"] = [5, -1]


def _collision_without_a_step(raw: Raw) -> None:
    r = _individual(raw)
    r["termination"] = ["collision", "running"]
    r["termination_step"] = [-1, -1]


def _step_beyond_the_run(raw: Raw) -> None:
    r = _individual(raw)
    r["termination"] = ["battery", "running"]
    r["termination_step"] = [101, -1]


def _halve_shares(raw: Raw) -> None:
    r = _individual(raw)
    r["behaviour_share"] = [v / 2 for v in r["behaviour_share"]]


def _negative_share(raw: Raw) -> None:
    _individual(raw)["behaviour_share"] = [1.5, -0.5, 0.0, 0.0]


def _nan_in_json_text(raw: Raw) -> object:
    _individual(raw)["fitness"] = 12345.5
    text = json.dumps(raw)
    assert text.count("12345.5") == 1
    return text.replace("12345.5", "NaN")


def _failure_report(raw: Raw) -> object:
    failure = BatchFailure(
        experiment_id=raw["experiment_id"],
        generation=raw["generation"],
        batch=raw["batch"],
        first_index=raw["first_index"],
        attempt=raw["attempt"],
        worker="host:9",
        error="MemoryError: out of memory",
    )
    return failure.model_dump(mode="json")


CASES: list[Any] = [
    ("not a mapping", lambda raw: [raw], "JSON array"),
    ("JSON text of an array", lambda raw: json.dumps([raw]), "JSON array"),
    ("a bare number", lambda raw: 3.5, "JSON number"),
    ("not JSON at all", lambda raw: b"\x80\x04garbage", "not valid JSON"),
    ("not a JSON value", lambda raw: {**raw, "worker": object()}, "not a JSON value"),
    ("extra top-level field", _set("extra", 1), "extra"),
    ("extra field in an individual", _set("results.1.extra", 1), "results.1.extra"),
    ("missing field", _apply(lambda raw: raw.pop("worker")), "worker"),
    ("string where a number belongs", _set("results.1.fitness", "0.5"), "results.1.fitness"),
    ("bool where an int belongs", _set("results.0.index", True), "results.0.index"),
    ("wrong experiment_id", _set("experiment_id", "exp-other"), "experiment_id"),
    ("wrong generation", _set("generation", 3), "generation"),
    ("wrong batch", _set("batch", 0), "batch"),
    ("wrong first_index", _set("first_index", 0), "first_index"),
    ("too few results", _apply(lambda raw: raw["results"].pop()), "3 individuals"),
    (
        "too many results",
        _apply(lambda raw: raw["results"].append({**raw["results"][-1], "index": 8})),
        "5 individuals",
    ),
    ("indices shifted by one", _apply(_shift_indices), "results[0].index=5"),
    ("indices out of order", _apply(_swap_first_two), "results[0].index=5"),
    ("duplicate index", _apply(_duplicate_index), "results[2].index=5"),
    ("NaN fitness", _set("results.1.fitness", float("nan")), "finite"),
    ("infinite copy fitness", _set("results.1.copy_fitness.0", float("inf")), "finite"),
    ("NaN behaviour share", _set("results.1.behaviour_share.0", float("nan")), "finite"),
    ("NaN in JSON text", _nan_in_json_text, "finite"),
    ("negative elapsed time", _set("elapsed_s", -1.0), "elapsed_s"),
    ("negative fitness", _apply(_negative_copies), "negative fitness"),
    ("copy_fitness one too long", _apply(_one_more_copy), "copy_fitness has 3 entries"),
    ("copy_fitness one too short", _apply(_drop_a_copy), "copy_fitness has 1 entries"),
    ("fitness not the sum of copies", _set("results.1.fitness", 123.0), "not the sum"),
    ("unknown termination name", _set("results.1.termination.0", "teleported"), "teleported"),
    ("termination list too short", _set("results.1.termination", ["running"]), "termination has"),
    ("survivor with a termination step", _apply(_running_with_a_step), "termination_step[0]=5"),
    ("termination without a step", _apply(_collision_without_a_step), "termination_step[0]=-1"),
    ("termination after the last step", _apply(_step_beyond_the_run), "termination_step[0]=101"),
    ("behaviour_share too short", _set("results.1.behaviour_share", [1.0]), "4 behaviours"),
    ("behaviour_share summing to 0.5", _apply(_halve_shares), "not a distribution"),
    ("behaviour_share with a negative entry", _apply(_negative_share), "not a distribution"),
    ("oversized payload", _set("padding", "x" * 200_000), "bytes of JSON"),
    ("oversized JSON text", lambda raw: b" " * 200_000 + json.dumps(raw).encode(), "bytes of JSON"),
    ("worker reported a failure", _failure_report, "out of memory"),
]


@pytest.mark.parametrize(("breaks", "mutate", "reason"), CASES, ids=[c[0] for c in CASES])
def test_rejects(
    job: EvaluationJob,
    good: Raw,
    breaks: str,
    mutate: Callable[[Raw], object],
    reason: str,
) -> None:
    raw = mutate(copy.deepcopy(good))
    with pytest.raises(InvalidResult) as caught:
        validate_result(job, raw)
    assert reason in caught.value.reason, f"{breaks}: {caught.value.reason}"


def test_max_bytes_bounds_any_result(job: EvaluationJob, good: Raw) -> None:
    with pytest.raises(InvalidResult, match="above the limit 200 "):
        validate_result(job, copy.deepcopy(good), max_bytes=200)


def test_reasons_are_bounded(job: EvaluationJob, good: Raw) -> None:
    raw = copy.deepcopy(good)
    raw["experiment_id"] = "x" * 10_000
    with pytest.raises(InvalidResult) as caught:
        validate_result(job, raw)
    assert len(caught.value.reason) <= 500


def test_claimed_job_id_names_the_job_a_result_answers(job: EvaluationJob, good: Raw) -> None:
    assert claimed_job_id(good) == job.job_id()
    assert claimed_job_id([good]) is None
    assert claimed_job_id({**good, "generation": "two"}) is None


def test_jobs_sharing_a_spec_dict_share_its_expectation_and_another_spec_gets_its_own(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    two, three = tiny_spec(), tiny_spec(copies=3)
    shared = two.model_dump(mode="json")  # as a coordinator builds an experiment's jobs

    def build(spec: dict[str, Any], batch: int) -> EvaluationJob:
        return EvaluationJob.build(
            experiment_id="exp-e",
            generation=0,
            batch=batch,
            first_index=2 * batch,
            attempt=1,
            spec=spec,
            generation_seed=1,
            chromosomes=chromosomes(two, 2),
        )

    first, sibling = build(shared, 0), build(shared, 1)
    assert first.spec is sibling.spec is shared
    other = build(three.model_dump(mode="json"), 2)
    assert Expectation.of(first).copies == 2
    derived: list[str] = []
    original = validate._expectation

    def counted(text: str) -> validate.Expectation:
        derived.append(text)
        return original(text)

    monkeypatch.setattr(validate, "_expectation", counted)
    assert Expectation.of(sibling).copies == 2
    assert derived == []  # the same dict: its JSON not dumped and derived again
    assert Expectation.of(other).copies == 3
    assert len(derived) == 1
