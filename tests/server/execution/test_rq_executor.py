"""`RQExecutor` with a real `UmevoWorker` (a burst-mode subprocess) on a real Redis."""

from __future__ import annotations

import json
import os
import time

import pytest
from redis.exceptions import ResponseError
from rq import Queue, Worker
from rq.job import Job, JobStatus
from rq.serializers import JSONSerializer

from core.evaluation.evaluate import evaluate
from server.execution.errors import InvalidResult
from server.execution.messages import BatchResult, EvaluationJob
from server.execution.rq_executor import (
    EVALUATE_FUNCTION,
    PARALLELISM_WITHOUT_WORKERS,
    RQExecutor,
)
from server.execution.validate import claimed_job_id, validate_result
from tests.worker.support import (
    GENERATION_SEED,
    RedisSandbox,
    assert_bit_identical,
    chromosomes,
    make_job,
    run_worker_process,
    tiny_spec,
)
from worker import jobs as worker_jobs
from worker.worker import refusal

pytestmark = pytest.mark.redis


def test_worker_results_are_bit_identical_to_direct_evaluate(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 6)
    direct = evaluate(spec, rows, GENERATION_SEED)
    assert direct.fitness.any()
    jobs = [
        make_job(spec, rows[:4], experiment_id=redis_sandbox.experiment_id, batch=0),
        make_job(spec, rows[4:], experiment_id=redis_sandbox.experiment_id, batch=1, first_index=4),
    ]
    for job in jobs:
        executor.submit(job)
    executor.submit(jobs[0])  # still queued: not a second copy
    assert executor.queue_depth() == 2

    worker = run_worker_process(redis_sandbox)
    assert worker.returncode == 0, worker.stderr

    by_id = {job.job_id(): job for job in jobs}
    results: list[BatchResult] = []
    deadline = time.monotonic() + 10
    while len(results) < len(jobs) and time.monotonic() < deadline:
        for raw in executor.poll(timeout_s=1.0):
            job_id = claimed_job_id(raw)
            assert job_id is not None
            results.append(validate_result(by_id[job_id], raw))
    assert len(results) == 2, worker.stderr
    assert executor.queue_depth() == 0

    assert_bit_identical(results, direct)
    for batch in results:  # hostname:pid of the worker's work horse, not this process
        _host, pid = batch.worker.rsplit(":", 1)
        assert pid.isdigit() and int(pid) != os.getpid()

    queue = Queue(
        redis_sandbox.queue, connection=redis_sandbox.connection, serializer=JSONSerializer
    )
    for job in jobs:
        # result_ttl 0: the result went to the results list, RQ keeps nothing of the job.
        assert queue.fetch_job(job.job_id()) is None


def test_jobs_are_stored_as_plain_json_that_rq_and_the_worker_read(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 3), experiment_id=redis_sandbox.experiment_id)
    executor.submit(job)
    data = redis_sandbox.connection.hget(Job.key_for(job.job_id()), "data")
    assert data is not None
    function, instance, args, kwargs = json.loads(data)  # not zlib-compressed
    assert (function, instance) == (EVALUATE_FUNCTION, None)
    assert EvaluationJob.model_validate(args[0]) == job
    assert kwargs == {
        "results_key": redis_sandbox.results_key,
        "trajectory": kwargs["trajectory"],  # its moving obstacles (test_trajectories.py)
    }

    plain = Job.fetch(job.job_id(), connection=redis_sandbox.connection, serializer=JSONSerializer)
    assert refusal(plain) is None  # what UmevoWorker checks before running it
    assert EvaluationJob.model_validate(plain.args[0]) == job


def test_a_finished_job_can_be_submitted_again(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 1), experiment_id=redis_sandbox.experiment_id)
    executor.submit(job)
    rq_job = executor.queue.fetch_job(job.job_id())
    assert rq_job is not None
    executor.queue.remove(rq_job)
    rq_job.set_status(JobStatus.FINISHED)
    assert executor.queue_depth() == 0
    executor.submit(job)
    assert executor.queue_depth() == 1


def test_poll_waits_up_to_the_timeout(executor: RQExecutor) -> None:
    started = time.monotonic()
    assert executor.poll(timeout_s=0.2) == []
    assert 0.15 <= time.monotonic() - started < 2.0
    started = time.monotonic()
    assert executor.poll(timeout_s=0) == []
    assert time.monotonic() - started < 0.5


def test_poll_drains_what_arrived_and_passes_garbage_through(
    redis_sandbox: RedisSandbox, executor: RQExecutor
) -> None:
    redis_sandbox.connection.rpush(redis_sandbox.results_key, b'{"a": 1}', b"not json", b"[1, 2]")
    arrived = executor.poll(timeout_s=1.0)
    assert arrived == [{"a": 1}, b"not json", [1, 2]]
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 1))
    for raw in arrived:
        with pytest.raises(InvalidResult):
            validate_result(job, raw)


def test_poll_bounds_how_many_it_drains(redis_sandbox: RedisSandbox) -> None:
    small = RQExecutor(
        redis_sandbox.url,
        queue=redis_sandbox.queue,
        results_key=redis_sandbox.results_key,
        max_batch=3,
    )
    redis_sandbox.connection.rpush(redis_sandbox.results_key, *[b"{}"] * 5)
    assert len(small.poll(timeout_s=1.0)) == 3
    assert len(small.poll(timeout_s=1.0)) == 2
    small.close()


def test_results_key_must_stay_under_umevo_results(redis_sandbox: RedisSandbox) -> None:
    assert worker_jobs.RESULTS_KEY == "umevo:results"
    with pytest.raises(ValueError, match="results_key"):
        RQExecutor(redis_sandbox.url, results_key="rq:queue:default")


def test_parallelism_counts_live_workers_and_reuses_the_count_for_its_ttl(
    redis_sandbox: RedisSandbox,
) -> None:
    def executor(ttl_s: float) -> RQExecutor:
        return RQExecutor(redis_sandbox.url, queue=redis_sandbox.queue, parallelism_ttl_s=ttl_s)

    cached = executor(3600.0)
    # No worker yet: a guess, looked up again next time rather than kept.
    assert cached.parallelism() == PARALLELISM_WITHOUT_WORKERS
    workers = [
        Worker(
            [redis_sandbox.queue],
            connection=redis_sandbox.connection,
            name=f"w{k}-{redis_sandbox.token}",
        )
        for k in range(2)
    ]
    workers[0].register_birth()
    try:
        assert cached.parallelism() == 1
        workers[1].register_birth()
        assert cached.parallelism() == 1  # within its time to live: the count is reused
        assert executor(0.0).parallelism() == 2
    finally:
        for worker in workers:
            worker.register_death()


def test_poll_takes_every_waiting_result_at_once_and_falls_back_without_blmpop(
    redis_sandbox: RedisSandbox, executor: RQExecutor, monkeypatch: pytest.MonkeyPatch
) -> None:
    texts = [json.dumps({"experiment_id": "e", "n": n}) for n in range(3)]
    redis_sandbox.connection.rpush(redis_sandbox.results_key, *texts)
    polled = executor.poll(0.5)
    assert polled == [json.loads(t) for t in texts]
    # Decoded once, the size known: validation need not encode them again.
    assert [r.json_bytes for r in polled] == [len(t) for t in texts]  # type: ignore[attr-defined]

    def old_redis(*args: object, **kwargs: object) -> None:
        raise ResponseError("unknown command 'BLMPOP', with args beginning with: ")

    monkeypatch.setattr(executor.connection, "blmpop", old_redis)
    redis_sandbox.connection.rpush(redis_sandbox.results_key, *texts[:2])
    assert executor.poll(0.5) == [json.loads(t) for t in texts[:2]]
    assert executor.poll(0.05) == []  # BLPOP and LPOP from now on
