"""`RQExecutor`: evaluation batches as RQ jobs on Redis, results back on one Redis list.

Each batch is enqueued as ``worker.jobs.evaluate_batch`` with RQ's JSON serializer and the
job's deterministic id. Workers (``worker.worker.UmevoWorker``) push each result onto
``results_key``; ``poll`` pops them there, so the coordinator never polls individual jobs.

Jobs are stored as `UncompressedJob`: RQ zlib-compresses every job's data, which cost the
coordinator ~4.5 ms per 50-chromosome job to save a quarter of its ~150 kB of base64
floats; uncompressed, it is the same JSON, which every RQ worker reads as it is.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from typing import Any

from redis import Redis
from redis.exceptions import ResponseError
from rq import Queue
from rq.exceptions import DuplicateJobError
from rq.job import Job, JobStatus
from rq.scripts import _build_hset_args
from rq.serializers import JSONSerializer

from server.execution.messages import (
    RESULTS_KEY,
    EvaluationJob,
    check_results_key,
)
from server.execution.rq_workers import live_workers, lost_jobs
from server.execution.trajectories import TrajectoryPublisher
from server.execution.validate import MAX_RESULT_BYTES, DecodedJSON

EVALUATE_FUNCTION = "worker.jobs.evaluate_batch"  # by name: the server need not import workers
PENDING = frozenset({JobStatus.QUEUED, JobStatus.STARTED, JobStatus.DEFERRED, JobStatus.SCHEDULED})

#: RQ's unique-enqueue script (``rq.scripts.UNIQUE_ENQUEUE_SCRIPT``: the job's hash unless a
#: job with its id exists, its TTL, its id pushed onto the queue) for all of a job's fields
#: but its data, which `RQExecutor.submit_many` writes after it in the same transaction with
#: HSETNX: a ~150 kB argument through Lua cost Redis ~0.4 ms of CPU per job, HSETNX ~0.15.
UNIQUE_ENQUEUE_WITHOUT_DATA = """
    if redis.call("EXISTS", KEYS[1]) == 1 then
        return 0
    end
    if #ARGV > 3 then
        redis.call("HSET", KEYS[1], unpack(ARGV, 4))
    end
    local ttl = tonumber(ARGV[3])
    if ttl and ttl > 0 then
        redis.call("EXPIRE", KEYS[1], ttl)
    end
    if ARGV[2] == "L" then
        redis.call("LPUSH", KEYS[2], ARGV[1])
    elseif ARGV[2] == "R" then
        redis.call("RPUSH", KEYS[2], ARGV[1])
    end
    return 1
"""

log = logging.getLogger(__name__)
MAX_POLL_S = 10.0  # longest single blocking wait for results
PARALLELISM_WITHOUT_WORKERS = 4
PARALLELISM_TTL_S = 2.0


class UncompressedJob(Job):
    """An RQ job whose data (the serializer's JSON text) is stored as is, not zlib-compressed.

    RQ's ``Job.restore`` falls back to the stored bytes when they are not zlib data (JSON
    never is: its first byte cannot start a zlib stream), so any worker reads these jobs.
    """

    def to_dict(self, include_meta: bool = True, include_result: bool = True) -> dict[str, Any]:
        data = self.data
        self._data = b""  # RQ's to_dict compresses self.data: give it nothing to compress
        try:
            obj: dict[str, Any] = super().to_dict(include_meta, include_result)
        finally:
            self._data = data
        obj["data"] = data
        return obj


class RQExecutor:
    """Submit to the RQ queue ``queue`` on ``redis_url``; poll ``results_key``.

    ``job_timeout_s`` bounds one batch's run time on a worker, ``result_ttl_s`` how long RQ
    keeps a finished job (default 0: its result went to ``results_key``, and storing it again
    costs the worker a compression and a write per job), ``failure_ttl_s`` how long
    a failed one stays in the failed registry for inspection, ``parallelism_ttl_s`` how long
    a count of live workers is reused. With ``carry_trajectories`` each generation's
    moving-obstacle trajectory is computed here once and carried to the workers through
    Redis (`server.execution.trajectories`) rather than computed by each of them: the next
    generation's as soon as a generation's jobs are out (`submit_many`), while they run.
    """

    def __init__(
        self,
        redis_url: str,
        queue: str = "umevo",
        job_timeout_s: int = 1800,
        result_ttl_s: int = 0,
        failure_ttl_s: int = 86_400,
        results_key: str = RESULTS_KEY,
        max_batch: int = 1000,
        parallelism_ttl_s: float = PARALLELISM_TTL_S,
        carry_trajectories: bool = True,
    ) -> None:
        check_results_key(results_key)
        # redis-py's default 5 s socket timeout would cut a blocking poll short.
        self.connection = Redis.from_url(
            redis_url, socket_timeout=MAX_POLL_S + 10.0, socket_connect_timeout=5.0
        )
        self.queue = Queue(
            queue, connection=self.connection, serializer=JSONSerializer, job_class=UncompressedJob
        )
        self.job_timeout_s = job_timeout_s
        self.result_ttl_s = result_ttl_s
        self.failure_ttl_s = failure_ttl_s
        self.results_key = results_key
        self.max_batch = max_batch
        self.parallelism_ttl_s = parallelism_ttl_s
        self._parallelism: tuple[int, float] | None = None  # (count, monotonic expiry)
        self._blmpop = True  # until Redis says it has no BLMPOP
        self._unique: Any = None  # RQ's unique-enqueue script, registered on first use
        self._trajectories = TrajectoryPublisher(self.connection) if carry_trajectories else None

    def submit(self, job: EvaluationJob) -> None:
        job_id = job.job_id()
        try:
            self._enqueue(job)
            return
        except DuplicateJobError:
            pass
        existing = self.queue.fetch_job(job_id)
        status = existing.get_status(refresh=False) if existing is not None else None
        if status in PENDING:
            log.debug("job %s is already %s; not submitting it again", job_id, status)
            return
        # A finished or failed job with this id: replace it so the batch runs again.
        if existing is not None:
            existing.delete()
        try:
            self._enqueue(job)
        except DuplicateJobError:
            log.debug("job %s was submitted concurrently; keeping that copy", job_id)

    def submit_many(self, jobs: Sequence[EvaluationJob]) -> None:
        """Submit the jobs (a generation's, say) in one transaction: one round trip for them
        all where `submit` takes two each (RQ's queue registration, then its unique enqueue),
        plus the script check redis-py makes before a pipeline that runs one. The same
        records as `submit` writes, with RQ's unique-enqueue script per job, less the job's
        data, which follows it in the transaction (`UNIQUE_ENQUEUE_WITHOUT_DATA`); a job whose
        id exists already then goes through `submit`, which decides as it always does."""
        if len(jobs) <= 1:
            for job in jobs:
                self.submit(job)
            return
        queue = self.queue
        prepared = [self._rq_job(job) for job in jobs]
        if self._unique is None:
            self._unique = self.connection.register_script(UNIQUE_ENQUEUE_WITHOUT_DATA)
        # One transaction, so that no worker sees a job before its data is written with it.
        with self.connection.pipeline(transaction=True) as pipe:
            pipe.sadd(queue.redis_queues_keys, queue.key)
            for rq_job in prepared:
                queue._prepare_for_queue(rq_job)
                ttl = rq_job.ttl if rq_job.ttl is not None else -1
                fields = _build_hset_args(rq_job)
                pairs = [(fields[i], fields[i + 1]) for i in range(0, len(fields), 2)]
                rest = [item for name, value in pairs if name != "data" for item in (name, value)]
                self._unique(
                    keys=[rq_job.key, queue.key], args=[rq_job.id, "R", ttl, *rest], client=pipe
                )
                pipe.hsetnx(rq_job.key, "data", dict(pairs)["data"])  # a duplicate keeps its own
            answers = pipe.execute()
        for job, answer in zip(jobs, answers[1::2], strict=True):
            if answer == 0:  # a job with this id exists: as `submit` handles a duplicate
                self.submit(job)
        if self._trajectories is not None and jobs[0].jobs_per_generation() > 1:
            # While these are evaluated: the next generation's, off the path to its dispatch.
            self._trajectories.publish_ahead(jobs[0])

    def poll(self, timeout_s: float) -> list[object]:
        if timeout_s > 0 and self._blmpop:
            raw = self._pop_blocking(timeout_s)
        else:
            raw = self._pop_blpop(timeout_s)
        return [decode_result(item) for item in raw]

    def _pop_blocking(self, timeout_s: float) -> list[bytes | str]:
        """Everything waiting (up to ``max_batch``), waiting up to ``timeout_s`` for the first,
        in one round trip (BLMPOP, Redis 7); BLPOP then LPOP on an older Redis."""
        try:
            popped: Any = self.connection.blmpop(
                min(timeout_s, MAX_POLL_S),
                1,
                self.results_key,
                direction="LEFT",
                count=self.max_batch,
            )
        except ResponseError as exc:
            if "unknown command" not in str(exc).lower():
                raise
            log.info("Redis has no BLMPOP (before 7.0): polling with BLPOP and LPOP")
            self._blmpop = False
            return self._pop_blpop(timeout_s)
        return [] if popped is None else list(popped[1])

    def _pop_blpop(self, timeout_s: float) -> list[bytes | str]:
        raw: list[bytes | str] = []
        if timeout_s > 0:
            # BLPOP's timeout 0 means forever, hence the branch.
            popped = self.connection.blpop([self.results_key], timeout=min(timeout_s, MAX_POLL_S))
            if popped is None:
                return []
            raw.append(popped[1])
        rest = self.connection.lpop(self.results_key, self.max_batch - len(raw))
        if rest:
            raw.extend(rest if isinstance(rest, list) else [rest])
        return raw

    def queue_depth(self) -> int:
        return self.queue.count

    def is_waiting(self, job_id: str) -> bool:
        # In the queue's own list, not merely "queued": a job a dying worker had already
        # taken sits in RQ's intermediate list with that status, and must be sent again.
        return self.connection.lpos(self.queue.key, job_id) is not None

    def parallelism(self) -> int:
        # Counted at most every parallelism_ttl_s: the count sizes batches (any size gives the
        # same results), and asking Redis at every generation costs a round trip on the path
        # between two generations. With no live worker yet, guess a few, so work stays
        # splittable when they arrive.
        now = time.monotonic()
        if self._parallelism is not None and now < self._parallelism[1]:
            return self._parallelism[0]
        count = len(live_workers(self.connection, queue=self.queue))
        if not count:
            self._parallelism = None  # until workers register, look each time
            return PARALLELISM_WITHOUT_WORKERS
        self._parallelism = (count, now + self.parallelism_ttl_s)
        return count

    def jobs_held_by(self, worker: str) -> list[str]:
        # A result names its worker hostname:pid (`server.execution.batch.worker_name`); an RQ
        # worker registers both, and the job it is running.
        held = []
        for rq_worker in live_workers(self.connection, queue=self.queue):
            if f"{rq_worker.hostname}:{rq_worker.pid}" == worker:
                job_id = rq_worker.get_current_job_id()
                if job_id:
                    held.append(job_id)
        return held

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        # Started by a worker whose heartbeat lapsed (`rq_workers`): re-dispatch now, not at
        # the deadline. RQ itself notices a dead worker's job only minutes later.
        return lost_jobs(self.connection, job_ids)

    def close(self) -> None:
        self.connection.close()

    def __enter__(self) -> RQExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _kwargs(self, job: EvaluationJob) -> dict[str, Any]:
        kwargs = {} if self.results_key == RESULTS_KEY else {"results_key": self.results_key}
        # A generation of one job is evaluated by one worker: carrying its trajectory would
        # only move the computation here, and add a write and a read.
        if self._trajectories is not None and job.jobs_per_generation() > 1:
            kwargs["trajectory"] = self._trajectories.key_for(job)
        return kwargs

    def _rq_job(self, job: EvaluationJob) -> Job:
        """The RQ job `_enqueue` would enqueue, not yet saved."""
        return self.queue.create_job(
            EVALUATE_FUNCTION,
            args=(job.to_json_dict(),),
            kwargs=self._kwargs(job),
            timeout=self.job_timeout_s,
            result_ttl=self.result_ttl_s,
            failure_ttl=self.failure_ttl_s,
            description=job.job_id(),  # RQ's default would repeat every chromosome
            job_id=job.job_id(),
            status=JobStatus.QUEUED,
        )

    def _enqueue(self, job: EvaluationJob) -> Job:
        return self.queue.enqueue_call(
            EVALUATE_FUNCTION,
            args=(job.to_json_dict(),),
            kwargs=self._kwargs(job),
            timeout=self.job_timeout_s,
            result_ttl=self.result_ttl_s,
            failure_ttl=self.failure_ttl_s,
            description=job.job_id(),  # RQ's default would repeat every chromosome
            job_id=job.job_id(),
            unique=True,
        )


def decode_result(item: bytes | str) -> object:
    """The JSON value in ``item`` (an object as a `DecodedJSON`, which knows its size), or
    ``item`` itself when too large or not JSON (so that ``validate_result`` names the
    problem)."""
    if len(item) > MAX_RESULT_BYTES:
        return item
    try:
        value: Any = json.loads(item)
    except (ValueError, RecursionError):
        return item
    if isinstance(value, dict):
        size = len(item) if isinstance(item, bytes) else len(item.encode("utf-8", "surrogatepass"))
        return DecodedJSON(value, json_bytes=size, text=item if isinstance(item, bytes) else None)
    return value
