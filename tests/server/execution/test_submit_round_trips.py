"""`RQExecutor.submit_many`: a generation's jobs go to Redis in one pipeline, as the same
records `submit` writes; the Redis round trips per job are counted on the connection."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from redis.connection import Connection
from rq.job import Job
from rq.serializers import JSONSerializer

from core.evaluation.evaluate import trajectory
from core.rng import generation_seed
from server.execution import trajectories
from server.execution.batch import job_spec
from server.execution.rq_executor import RQExecutor
from tests.worker.support import (
    RedisSandbox,
    chromosomes,
    make_job,
    run_worker_process,
    tiny_spec,
)

pytestmark = pytest.mark.redis


@contextmanager
def round_trips() -> Iterator[list[int]]:
    """Count what is sent to Redis: one packed send is one round trip (a pipeline's commands
    go in one)."""
    sent = [0]
    original = Connection.send_packed_command

    def counting(self: Connection, command: object, check_health: bool = True) -> None:
        sent[0] += 1
        original(self, command, check_health)  # type: ignore[arg-type]

    Connection.send_packed_command = counting  # type: ignore[method-assign]
    try:
        yield sent
    finally:
        Connection.send_packed_command = original  # type: ignore[method-assign]


def _generation(sandbox: RedisSandbox, generation: int, jobs: int = 4) -> list:  # type: ignore[type-arg]
    spec = tiny_spec()
    rows = chromosomes(spec, 2 * jobs)
    return [
        make_job(
            spec,
            rows[2 * b : 2 * b + 2],
            experiment_id=sandbox.experiment_id,
            generation=generation,
            batch=b,
            first_index=2 * b,
        )
        for b in range(jobs)
    ]


def test_a_generations_jobs_cost_one_round_trip_together_where_each_cost_two(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    executor.submit_many(_generation(redis_sandbox, 0))  # scripts warmed; 1's trajectory out
    together, one_by_one = _generation(redis_sandbox, 1), _generation(redis_sandbox, 5)
    with round_trips() as sent:
        executor.submit_many(together)
    # redis-py's SCRIPT EXISTS before a pipeline with a script, the pipeline, and the next
    # generation's trajectory published ahead (this one's was, with generation 0's jobs).
    assert sent[0] == 3
    with round_trips() as sent:
        for job in one_by_one:
            executor.submit(job)
    # The generation's trajectory is published with its first job (one round trip), then two
    # per job.
    assert sent[0] == 1 + 2 * len(one_by_one)
    assert executor.queue_depth() == 12


def test_the_next_generations_trajectory_is_published_while_a_generation_is_out(
    redis_sandbox: RedisSandbox, executor: RQExecutor, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = _generation(redis_sandbox, 0)
    executor.submit_many(first)
    spec = job_spec(first[0])
    expected = trajectory(spec, generation_seed(spec.seed, 1))
    computed: list[int] = []

    def counting(spec_: object, seed: int) -> np.ndarray:
        computed.append(seed)
        return trajectory(spec_, seed)  # type: ignore[arg-type]

    monkeypatch.setattr(trajectories, "trajectory", counting)
    following = _generation(redis_sandbox, 1)
    following = [
        job.model_copy(update={"generation_seed": generation_seed(spec.seed, 1)})
        for job in following
    ]
    executor.submit_many(following)
    # Generation 1's jobs name the key written ahead, which holds its trajectory bit for bit;
    # what was computed now is generation 2's, ahead again.
    assert computed == [generation_seed(spec.seed, 2)]
    rq_job = Job.fetch(
        following[0].job_id(), connection=executor.connection, serializer=JSONSerializer
    )
    key = rq_job.kwargs["trajectory"]
    raw = executor.connection.get(key)
    np.testing.assert_array_equal(
        np.frombuffer(raw, dtype="<f8").view(np.uint64),
        np.ascontiguousarray(expected, dtype="<f8").ravel().view(np.uint64),
    )


def test_jobs_submitted_together_are_the_records_submit_writes_and_duplicates_stay_single(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    alone, together = _generation(redis_sandbox, 0, 2), _generation(redis_sandbox, 1, 2)
    for job in alone:
        executor.submit(job)
    executor.submit_many(together)
    executor.submit_many(together)  # still queued: no second copy
    assert executor.queue_depth() == 4
    varying = {"created_at", "enqueued_at", "data", "description", "last_heartbeat"}

    def record(job_id: str) -> dict[bytes, bytes]:
        raw = executor.connection.hgetall(f"rq:job:{job_id}")
        return {k: v for k, v in raw.items() if k.decode() not in varying}

    assert record(together[0].job_id()) == record(alone[0].job_id())
    worker = run_worker_process(redis_sandbox)
    assert worker.returncode == 0, worker.stderr
    assert executor.connection.llen(redis_sandbox.results_key) == 4  # each job ran once


def test_a_job_submitted_with_its_generation_reads_back_whole_and_a_duplicate_keeps_its_data(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    # `submit_many` writes a job's data apart from its other fields, in the same transaction.
    jobs = _generation(redis_sandbox, 0, 2)
    executor.submit_many(jobs)
    key = Job.key_for(jobs[0].job_id())
    written = executor.connection.hget(key, "data")
    executor.submit_many(jobs)  # still queued: neither its record nor its data rewritten
    assert executor.connection.hget(key, "data") == written
    for job in jobs:
        rq_job = Job.fetch(job.job_id(), connection=executor.connection, serializer=JSONSerializer)
        assert rq_job.func_name == "worker.jobs.evaluate_batch"
        assert list(rq_job.args) == [job.to_json_dict()]
        assert rq_job.get_status() == "queued"
    assert executor.queue_depth() == 2
