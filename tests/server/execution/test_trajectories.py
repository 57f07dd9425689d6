"""A generation's moving-obstacle trajectory computed once by the `RQExecutor` and carried
to the workers through Redis (`server.execution.trajectories`): what a worker evaluates with
it is bit for bit what it computes alone, and a key whose bytes are not what it names is not
used."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np
import pytest
from rq.job import Job

from core.evaluation import evaluate as evaluation
from server.execution.messages import BatchResult, EvaluationJob
from server.execution.rq_executor import RQExecutor
from server.execution.trajectories import TRAJECTORY_PREFIX
from server.execution.validate import validate_result
from tests.worker.support import (
    GENERATION_SEED,
    RedisSandbox,
    assert_bit_identical,
    chromosomes,
    make_job,
    tiny_spec,
)
from worker import jobs as worker_jobs
from worker.worker import UmevoWorker

pytestmark = pytest.mark.redis


def _two_jobs(sandbox: RedisSandbox, spec: Any, rows: Any, split: int) -> list[EvaluationJob]:
    """One generation's rows as two jobs, split at row `split`."""
    return [
        make_job(spec, rows[:split], experiment_id=sandbox.experiment_id, batch=0),
        make_job(
            spec, rows[split:], experiment_id=sandbox.experiment_id, batch=1, first_index=split
        ),
    ]


def _trajectory_key(sandbox: RedisSandbox, job: EvaluationJob) -> str:
    data = sandbox.connection.hget(Job.key_for(job.job_id()), "data")
    assert data is not None
    key: str = json.loads(data)[3]["trajectory"]
    return key


def _run_in_process(sandbox: RedisSandbox, jobs: list[EvaluationJob]) -> list[BatchResult]:
    """A real `UmevoWorker` in burst mode in this process (its trajectory cache observable),
    the validated results in job order."""
    worker_jobs._received.clear()
    worker = UmevoWorker([sandbox.queue], connection=sandbox.connection, name=sandbox.worker_name())
    worker.work(burst=True, logging_level="WARNING")
    raw = [json.loads(item) for item in sandbox.connection.lrange(sandbox.results_key, 0, -1)]
    by_id = {job.job_id(): job for job in jobs}
    results = [
        validate_result(by_id[f"umevo-{r['experiment_id']}-g{r['generation']}-b{r['batch']}-a1"], r)
        for r in raw
    ]
    return sorted(results, key=lambda r: r.first_index)


def test_the_trajectory_is_written_once_under_the_digest_of_its_bytes(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 4)
    jobs = _two_jobs(redis_sandbox, spec, rows, 2)
    for job in jobs:
        executor.submit(job)
    key = _trajectory_key(redis_sandbox, jobs[0])
    assert _trajectory_key(redis_sandbox, jobs[1]) == key  # one per generation
    raw = redis_sandbox.connection.get(key)
    assert raw == evaluation.trajectory(spec, GENERATION_SEED).astype("<f8").tobytes()
    assert key == TRAJECTORY_PREFIX + hashlib.blake2b(raw, digest_size=16).hexdigest()


def test_only_the_latest_three_generations_trajectories_stay_in_redis(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    # The one before (late answers), the one out, and the next (published ahead).
    spec = tiny_spec()
    keys = []
    for generation in range(4):
        job = make_job(
            spec, chromosomes(spec, 1), experiment_id=redis_sandbox.experiment_id
        ).model_copy(update={"generation": generation, "generation_seed": 100 + generation})
        executor.submit(job)
        keys.append(_trajectory_key(redis_sandbox, job))
    assert len(set(keys)) == 4
    assert [redis_sandbox.connection.exists(k) for k in keys] == [0, 1, 1, 1]
    for key in keys:
        redis_sandbox.connection.delete(key)


@pytest.mark.parametrize("carried", ["as written", "tampered with"])
def test_a_worker_evaluates_with_the_carried_trajectory_bit_for_bit(
    redis_sandbox: RedisSandbox, executor: RQExecutor, carried: str
) -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 5)
    direct = evaluation.evaluate(spec, rows, GENERATION_SEED)
    jobs = _two_jobs(redis_sandbox, spec, rows, 3)
    for job in jobs:
        executor.submit(job)
    key = _trajectory_key(redis_sandbox, jobs[0])
    if carried == "tampered with":  # other poses under the key: not what its name says
        poses = evaluation.trajectory(spec, GENERATION_SEED) + 0.01
        redis_sandbox.connection.set(key, poses.astype("<f8").tobytes())
    evaluation._trajectory.cache_clear()
    evaluation._PROVIDED.clear()

    results = _run_in_process(redis_sandbox, jobs)

    assert_bit_identical(results, direct)
    computed = evaluation._trajectory.cache_info().misses
    assert computed == (0 if carried == "as written" else 1)  # once, for both jobs
    redis_sandbox.connection.delete(key)


def test_a_generation_of_one_job_carries_no_trajectory(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    spec = tiny_spec()
    whole = make_job(
        spec, chromosomes(spec, spec.ga.population_size), experiment_id=redis_sandbox.experiment_id
    )
    executor.submit(whole)
    data = redis_sandbox.connection.hget(Job.key_for(whole.job_id()), "data")
    assert data is not None
    assert "trajectory" not in json.loads(data)[3]  # its one worker computes it, as before


def test_a_provided_trajectory_must_fit_the_spec() -> None:
    spec = tiny_spec()
    poses = evaluation.trajectory(spec, GENERATION_SEED)
    with pytest.raises(ValueError, match="shape"):
        evaluation.provide_trajectory(spec, 1, poses[:-1])
    bad = poses.copy()
    bad[3, 0, 0] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        evaluation.provide_trajectory(spec, 1, bad)
