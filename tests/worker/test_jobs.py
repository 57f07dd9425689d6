"""`worker.jobs` without Redis: the result it builds (the batch of `server.execution.batch`),
the failures it refuses to send, and the preparation of the next generation while idle."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from core.evaluation import evaluate as evaluation
from core.rng import generation_seed
from server.execution import batch
from tests.worker.support import chromosomes, make_job, tiny_spec
from worker import jobs


def test_the_rq_job_returns_the_shared_batch_computation() -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 3), first_index=5)
    via_rq = jobs.evaluate_batch(job.to_json_dict())  # outside RQ: nothing pushed
    direct = batch.run_job(job.to_json_dict(), via_rq["worker"])
    timings = {"elapsed_s": 0.0, "evaluation_cpu_s": 0.0}
    assert {**via_rq, **timings} == {**direct, **timings}


def test_a_result_with_a_non_finite_number_is_never_sent(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 2))
    real = batch.evaluate

    def broken(*args: Any) -> Any:
        result = real(*args)
        result.fitness[0] = np.nan
        return result

    monkeypatch.setattr(batch, "evaluate", broken)
    with pytest.raises(ValueError, match="must be finite"):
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
