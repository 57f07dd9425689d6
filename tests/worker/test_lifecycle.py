"""A `UmevoWorker` runs each job in two transactions (`worker.lifecycle`) and leaves Redis as
RQ's own path with ``result_ttl=0`` leaves it; a finished job's result and its end land
together."""

from __future__ import annotations

import json
from typing import Any

import pytest
from redis import Redis
from redis.client import Pipeline
from rq.job import Job
from rq.registry import StartedJobRegistry

from core.evaluation import evaluate as evaluation
from server.execution.rq_executor import RQExecutor
from server.execution.rq_workers import lost_jobs
from tests.worker.support import RedisSandbox, chromosomes, make_job, tiny_spec
from worker import jobs as worker_jobs
from worker import lifecycle
from worker.worker import UmevoWorker

pytestmark = pytest.mark.redis


def _round_trips(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Counts every command or pipeline this process sends (one round trip each)."""
    sent: list[str] = []

    command, execute = Redis.execute_command, Pipeline.execute

    def one_command(self, *args, **options):  # type: ignore[no-untyped-def]
        sent.append(str(args[0]))
        return command(self, *args, **options)

    def one_pipeline(self, *args, **options):  # type: ignore[no-untyped-def]
        sent.append("pipeline")
        return execute(self, *args, **options)

    monkeypatch.setattr(Redis, "execute_command", one_command)
    monkeypatch.setattr(Pipeline, "execute", one_pipeline)
    return sent


def test_a_job_takes_a_few_round_trips_and_leaves_redis_as_rqs_own_path_would(
    redis_sandbox: RedisSandbox, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = tiny_spec()
    executor = RQExecutor(
        redis_sandbox.url, queue=redis_sandbox.queue, results_key=redis_sandbox.results_key
    )
    submitted = [
        make_job(
            spec, chromosomes(spec, 2, seed=g), experiment_id=redis_sandbox.experiment_id
        ).model_copy(update={"generation": g})
        for g in range(4)
    ]
    for job in submitted:
        executor.submit(job)
    worker_jobs.warm_up()
    rq_worker = UmevoWorker(
        [redis_sandbox.queue],
        connection=Redis.from_url(redis_sandbox.url),
        name=redis_sandbox.worker_name(),
    )
    rq_worker.bootstrap(logging_level="WARNING")
    rq_worker.stop_beating()  # its beats would be counted too
    sent = _round_trips(monkeypatch)
    for _ in submitted:
        found = rq_worker.dequeue_job_and_maintain_ttl(None)
        assert found is not None
        rq_worker.execute_job(*found)
    monkeypatch.undo()
    # Per job: take it (LMOVE), read it (HGETALL), start it, finish it; one suspension check
    # for all of them. RQ's own path took about 20.
    assert len(sent) <= 4 * len(submitted) + 2, sent
    connection = redis_sandbox.connection
    results = [json.loads(r) for r in connection.lrange(redis_sandbox.results_key, 0, -1)]
    assert [r["generation"] for r in results] == [0, 1, 2, 3]
    assert all(r["evaluation_cpu_s"] > 0 for r in results)
    for job in submitted:  # result_ttl 0: the job and its execution are gone
        assert not connection.exists(Job.key_for(job.job_id()))
        assert not connection.exists(f"rq:executions:{job.job_id()}")
    assert StartedJobRegistry(redis_sandbox.queue, connection=connection).count == 0
    assert not connection.llen(f"rq:queue:{redis_sandbox.queue}:intermediate")
    assert not connection.scard(rq_worker.executions_key)
    worker_hash = connection.hgetall(rq_worker.key)
    assert worker_hash[b"state"] == b"idle"
    assert int(worker_hash[b"successful_job_count"]) == len(submitted)
    rq_worker.teardown()


def test_while_a_job_runs_rq_sees_it_started_by_its_worker(
    redis_sandbox: RedisSandbox, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = tiny_spec()
    executor = RQExecutor(
        redis_sandbox.url, queue=redis_sandbox.queue, results_key=redis_sandbox.results_key
    )
    job = make_job(spec, chromosomes(spec, 2), experiment_id=redis_sandbox.experiment_id)
    executor.submit(job)
    rq_worker = UmevoWorker(
        [redis_sandbox.queue],
        connection=Redis.from_url(redis_sandbox.url),
        name=redis_sandbox.worker_name(),
    )
    rq_worker.bootstrap(logging_level="WARNING")
    seen: dict[str, object] = {}
    real = worker_jobs.evaluate_job

    def looking(request, name):  # type: ignore[no-untyped-def]
        connection = redis_sandbox.connection
        fields = connection.hmget(Job.key_for(job.job_id()), "status", "worker_name")
        seen["fields"] = fields
        seen["current"] = rq_worker.get_current_job_id()
        seen["started"] = StartedJobRegistry(redis_sandbox.queue, connection=connection).count
        seen["lost_while_alive"] = lost_jobs(connection, [job.job_id()])
        seen["results_meanwhile"] = connection.llen(redis_sandbox.results_key)
        return real(request, name)

    monkeypatch.setattr(worker_jobs, "evaluate_job", looking)
    found = rq_worker.dequeue_job_and_maintain_ttl(None)
    assert found is not None
    rq_worker.execute_job(*found)
    assert seen["fields"] == [b"started", rq_worker.name.encode()]
    assert seen["current"] == job.job_id() and seen["started"] == 1
    assert seen["lost_while_alive"] == []
    # The result is pushed with the job's end, not before it.
    assert seen["results_meanwhile"] == 0
    assert redis_sandbox.connection.llen(redis_sandbox.results_key) == 1
    rq_worker.teardown()


def _generations_in_two_jobs(sandbox: RedisSandbox, generations: int = 1) -> list[Any]:
    """Generations each split in two jobs, submitted as the coordinator does: each
    generation's trajectory is carried (written to Redis and named by its jobs)."""
    spec = tiny_spec()
    executor = RQExecutor(sandbox.url, queue=sandbox.queue, results_key=sandbox.results_key)
    submitted = []
    for g in range(generations):
        rows = chromosomes(spec, 4, seed=g)
        jobs = [
            make_job(spec, rows[:2], experiment_id=sandbox.experiment_id, generation=g),
            make_job(
                spec,
                rows[2:],
                experiment_id=sandbox.experiment_id,
                generation=g,
                batch=1,
                first_index=2,
            ),
        ]
        executor.submit_many(jobs)
        submitted += jobs
    return submitted


def _quiet_worker(sandbox: RedisSandbox) -> UmevoWorker:
    """A registered worker whose heartbeat thread runs but does not beat within a test."""
    worker_jobs.warm_up()
    worker_jobs._received.clear()
    rq_worker = UmevoWorker(
        [sandbox.queue],
        connection=Redis.from_url(sandbox.url),
        name=sandbox.worker_name(),
        heartbeat_s=3600,
    )
    rq_worker.bootstrap(logging_level="WARNING")
    return rq_worker


def test_a_waiting_worker_takes_each_job_in_four_round_trips_its_trajectory_read_in_the_first(
    redis_sandbox: RedisSandbox, monkeypatch: pytest.MonkeyPatch
) -> None:
    jobs = _generations_in_two_jobs(redis_sandbox, generations=2)
    rq_worker = _quiet_worker(redis_sandbox)
    evaluation._trajectory.cache_clear()
    evaluation._PROVIDED.clear()
    sent = _round_trips(monkeypatch)
    per_job = []
    for _ in jobs:
        before = len(sent)
        found = rq_worker.dequeue_job_and_maintain_ttl(timeout=5)  # as the work loop waits
        assert found is not None
        rq_worker.execute_job(*found)
        per_job.append(sent[before:])
    monkeypatch.undo()
    # After the first job (the worker's first state write, maintenance, the server's
    # version): the blocking pop (no look first: nothing to prepare; no state write: the
    # last finish left the worker idle), the job's hash, start and finish. The trajectory
    # is read in the start of each generation's first job here, never in a GET of its own.
    assert per_job[1:] == [["BLMOVE", "HGETALL", "pipeline", "pipeline"]] * 3, per_job
    assert "GET" not in per_job[0]
    assert evaluation._trajectory.cache_info().misses == 0  # carried, not computed
    connection = redis_sandbox.connection
    results = [json.loads(r) for r in connection.lrange(redis_sandbox.results_key, 0, -1)]
    assert [(r["generation"], r["batch"]) for r in results] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert connection.hget(rq_worker.key, "state") == b"idle"
    rq_worker.teardown()


def test_a_start_transaction_refused_for_its_trajectory_read_starts_the_job_without_it(
    redis_sandbox: RedisSandbox, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    # As Redis refuses a command it may not queue (an account that may not read the key):
    # the whole transaction is aborted, nothing of it applied.
    jobs = _generations_in_two_jobs(redis_sandbox)
    rq_worker = _quiet_worker(redis_sandbox)
    monkeypatch.setattr(lifecycle, "_prefetching", [True])
    monkeypatch.setattr(
        Pipeline, "get", lambda self, name: self.execute_command("NO-SUCH-COMMAND", name)
    )
    evaluation._trajectory.cache_clear()
    evaluation._PROVIDED.clear()
    for _ in jobs:
        found = rq_worker.dequeue_job_and_maintain_ttl(timeout=5)
        assert found is not None
        rq_worker.execute_job(*found)
    assert lifecycle._prefetching == [False]  # read apart from now on
    assert "refused" in caplog.text
    connection = redis_sandbox.connection
    results = [json.loads(r) for r in connection.lrange(redis_sandbox.results_key, 0, -1)]
    assert sorted(r["batch"] for r in results) == [0, 1]
    assert evaluation._trajectory.cache_info().misses == 0  # read apart, still carried
    for job in jobs:  # one execution each, as without the refusal: all of them ended
        assert not connection.exists(f"rq:executions:{job.job_id()}")
    assert StartedJobRegistry(redis_sandbox.queue, connection=connection).count == 0
    assert not connection.scard(rq_worker.executions_key)
    rq_worker.teardown()
