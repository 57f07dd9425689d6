"""Which RQ workers are alive, and which jobs died with their worker: one rule for the
``/workers`` listing, ``umevo_live_workers``, the executor's worker count and the
coordinator's recovery of lost batches.

A worker is alive while its Redis key exists and was registered whole. A `UmevoWorker`
beats every ``UMEVO_WORKER_HEARTBEAT_S`` (busy or idle) and its key expires three beats
after the last one, so a SIGKILLed, frozen or cut-off worker drops out within seconds; RQ
itself forgets a worker whose key is gone (``Worker.all``). Freshness is judged by Redis's
clock (the key's TTL), never by comparing the worker's clock with this host's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rq import Queue, Worker
from rq.job import Job, JobStatus
from rq.worker import BaseWorker

# A job a worker has taken: `UmevoWorker` names itself on the job as it takes it, while RQ
# still has it queued, and RQ marks it started a moment later.
TAKEN = frozenset({JobStatus.QUEUED.value, JobStatus.STARTED.value})


def live_workers(connection: Any, queue: Queue | None = None) -> list[BaseWorker]:
    """RQ workers alive now (of ``queue``, if given)."""
    found = Worker.all(connection=connection, queue=queue)
    # A key brought back by a late stray write alone (no birth) is not a registered worker.
    return [w for w in found if w.birth_date is not None]


def lost_jobs(connection: Any, job_ids: Sequence[str]) -> list[str]:
    """Those of ``job_ids`` that a worker took and that worker is dead: their result will
    never come. A job still queued, finished, failed or gone from Redis is not lost here
    (a finished job's result may still wait in the results list; the deadline covers jobs
    Redis lost)."""
    if not job_ids:
        return []
    with connection.pipeline(transaction=False) as pipe:
        for job_id in job_ids:
            pipe.hmget(Job.key_for(job_id), "status", "worker_name")
        rows = pipe.execute()
    started = [
        (job_id, _text(name) or "")
        for job_id, (status, name) in zip(job_ids, rows, strict=True)
        if _text(status) in TAKEN and name
    ]
    if not started:
        return []
    with connection.pipeline(transaction=False) as pipe:
        for _, name in started:
            pipe.hmget(Worker.redis_worker_namespace_prefix + name, "birth", "death")
        workers = pipe.execute()
    return [
        job_id
        for (job_id, _), (birth, death) in zip(started, workers, strict=True)
        if birth is None or death is not None
    ]


def _text(value: bytes | str | None) -> str | None:
    return value.decode() if isinstance(value, bytes) else value
