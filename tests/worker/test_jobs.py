"""`worker.jobs` without Redis: the result it builds, the failures it refuses to send, and the
preparation of the next generation while idle."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from core.evaluation import evaluate as evaluation
from core.rng import generation_seed
from server.execution.messages import BatchResult
from server.execution.validate import validate_result
from tests.worker.support import chromosomes, make_job, tiny_spec
from worker import jobs


def test_the_result_dict_is_exactly_the_batch_result_models_dump() -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 3), first_index=5)
    message = jobs.run_job(job.to_json_dict(), "host:1")

    parsed = BatchResult.model_validate(message, strict=True)
    assert parsed.model_dump(mode="json") == message
    assert json.dumps(parsed.model_dump(mode="json")) == json.dumps(message)  # same key order
    assert validate_result(job, json.dumps(message)) == parsed
    assert [r["index"] for r in message["results"]] == [5, 6, 7]


def test_a_result_with_a_non_finite_number_is_never_sent(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 2))
    real = jobs.evaluate

    def broken(*args: Any) -> Any:
        result = real(*args)
        result.fitness[0] = np.nan
        return result

    monkeypatch.setattr(jobs, "evaluate", broken)
    with pytest.raises(ValueError, match="not JSON compliant"):
        jobs.evaluate_batch(job.to_json_dict())  # outside RQ: raises, pushes nothing


def test_an_idle_worker_prepares_the_next_generation_once(monkeypatch: pytest.MonkeyPatch) -> None:
    prepared: list[tuple[Any, int]] = []
    monkeypatch.setattr(jobs, "prepare", lambda spec, seed: prepared.append((spec, seed)))
    monkeypatch.setattr(jobs, "_upcoming", [])
    assert jobs.prepare_next_generation() is False  # nothing run yet

    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 2)).model_copy(update={"generation": 6})
    jobs.evaluate_batch(job.to_json_dict())
    assert jobs.prepare_next_generation() is True
    assert prepared == [(spec, generation_seed(spec.seed, 7))]
    assert jobs.prepare_next_generation() is False  # once per finished job


def test_preparing_fills_the_cache_evaluate_uses() -> None:
    spec = tiny_spec()
    seed = generation_seed(spec.seed, 3)
    evaluation._trajectory.cache_clear()
    evaluation.prepare(spec, seed)
    before = evaluation._trajectory.cache_info()
    evaluation.evaluate(spec, chromosomes(spec, 1), seed)
    after = evaluation._trajectory.cache_info()
    assert (after.hits - before.hits, after.misses - before.misses) == (1, 0)
