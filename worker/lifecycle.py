"""A job's RQ bookkeeping in two round trips to Redis instead of about twenty.

RQ's own path through one job (``SimpleWorker.execute_job``: prepare the execution, prepare
the job, perform it, set its heartbeat, handle its success under a WATCH on its dependents,
delete it and its executions, set the worker idle) sends some 75 commands in about 20 round
trips, most of them for features the service does not use (dependents, result storage,
repeats, callbacks). A `UmevoWorker` runs its jobs through `run`, which writes the same
records RQ writes, with RQ's own helpers, in two transactions:

- `start`: the execution (RQ's ``Execution.create``: its hash, the job's execution registry,
  the started registry, the worker's execution index), the worker busy, the job started and
  named with its worker, out of the intermediate list; and the generation's moving-obstacle
  trajectory read, when the job names one this process has not read yet (a GET in the same
  transaction instead of a round trip of its own). Anything that reads RQ's records
  (``Worker.all``, ``get_current_job_id``, `server.execution.rq_workers.lost_jobs`,
  ``rq info``) sees what it would see under RQ's path.
- `finish`: the result pushed onto the coordinator's results list (``worker.jobs`` defers its
  push to here), the worker's counters, the job and its execution deleted (RQ's
  ``result_ttl=0``, what `RQExecutor` submits), the worker idle. The result and the job's end
  land together: a worker that dies between them cannot leave a delivered job still
  "started".

A job that asks for what this path leaves out (a kept result, ``result_ttl != 0``, or a rate
limit) finishes through RQ's own ``_finalize_success``; a job that raises through RQ's
``_finalize_failure``, after its failure report is pushed.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from redis.exceptions import ResponseError
from rq.executions import Execution
from rq.job import Job, JobStatus
from rq.results import Result
from rq.timeouts import JobTimeoutException
from rq.utils import now
from rq.worker import WorkerStatus

import worker.jobs

if TYPE_CHECKING:
    from rq import Queue
    from rq.worker import BaseWorker


def run(rq_worker: BaseWorker, job: Job, queue: Queue) -> bool:
    """Start, perform and finish ``job`` (already checked by `worker.worker.refusal`); True if
    it returned. Like RQ's ``perform_job``, anything the job raises, ``SystemExit`` included,
    is the job's failure."""
    execution, trajectory = start(rq_worker, job, queue)
    with worker.jobs.deferred_pushes() as pushes, worker.jobs.prefetched_trajectory(*trajectory):
        try:
            job.started_at = now()
            timeout = job.timeout or queue.DEFAULT_TIMEOUT
            with rq_worker.death_penalty_class(timeout, JobTimeoutException, job_id=job.id):
                return_value = job.perform()
        except:  # noqa: E722 -- RQ's perform_job catches everything the job raises, too
            exc_info = sys.exc_info()
            _push_now(rq_worker, pushes)  # the BatchFailure, if the job made one
            rq_worker._finalize_failure(job, queue, execution, exc_info)
            rq_worker.set_state(WorkerStatus.IDLE)
            return False
    if job.get_result_ttl(rq_worker.default_result_ttl) != 0 or job.has_rate_limit:
        _push_now(rq_worker, pushes)
        rq_worker._finalize_success(job, queue, execution, return_value)
        rq_worker.set_state(WorkerStatus.IDLE)
        return True
    finish(rq_worker, job, execution, pushes)
    return True


def start(
    rq_worker: BaseWorker, job: Job, queue: Queue
) -> tuple[Execution, tuple[str | None, object]]:
    """One transaction: the job is started by this worker, as RQ's ``prepare_execution`` and
    ``prepare_job_execution`` together record it; and the generation's trajectory read, if
    the job names one this process has not received (`worker.jobs.wanted_trajectory`).
    Returns the execution and (the trajectory's key, what was under it), (None, None) if
    none was read."""
    ttl = rq_worker.get_heartbeat_ttl(job)
    key = worker.jobs.wanted_trajectory(job.kwargs) if _prefetching[0] else None
    try:
        execution, answers = _start(rq_worker, job, queue, ttl, key)
    except ResponseError as exc:
        if key is None or not _aborted(exc):
            raise
        # The whole transaction was refused (EXECABORT), e.g. by an account that may not
        # read the key: nothing was written. Start without it; the job reads it alone.
        _prefetching[0] = False
        rq_worker.log.warning(
            "Worker %s: reading the trajectory in a job's start transaction was refused; "
            "reading it apart from now on",
            rq_worker.name,
        )
        execution, answers = _start(rq_worker, job, queue, ttl, None)
        key = None
    rq_worker.execution = execution
    return execution, (key, answers[-1] if key is not None else None)


# Whether `start` reads a job's trajectory in its transaction (until Redis refuses it once).
_prefetching = [True]


def _aborted(exc: ResponseError) -> bool:
    """Whether ``exc``, raised by a transaction run with ``raise_on_error=False``, is one that
    Redis refused before EXEC (a command it would not queue: nothing of it applied). The only
    other ResponseError redis-py raises there is its count of the answers not matching."""
    return "Wrong number of response items" not in str(exc)


def _start(
    rq_worker: BaseWorker, job: Job, queue: Queue, ttl: int, key: str | None
) -> tuple[Execution, list[object]]:
    with rq_worker.connection.pipeline() as pipe:
        execution = Execution.create(job, ttl, pipeline=pipe, worker_name=rq_worker.name)
        rq_worker.set_state(WorkerStatus.BUSY, pipeline=pipe)
        job.prepare_for_execution(rq_worker.name, pipeline=pipe)  # started, and by whom
        pipe.persist(job.key)
        if len(rq_worker.queues) == 1:  # one queue: RQ dequeued through its intermediate list
            pipe.lrem(queue.intermediate_queue_key, 1, job.id)
        if key is not None:
            pipe.get(key)
        # An error at EXEC (the rest applied) is raised as before, unless it is the GET's:
        # then the trajectory is not there. One refused before EXEC aborts it all and raises.
        answers: list[object] = pipe.execute(raise_on_error=False)
    failed = [a for a in (answers[:-1] if key is not None else answers) if isinstance(a, Exception)]
    if failed:
        raise failed[0]
    return execution, answers


def finish(
    rq_worker: BaseWorker, job: Job, execution: Execution, pushes: list[tuple[str, str]]
) -> None:
    """One transaction: the job's result pushes, the worker's counters, the job deleted with
    its execution (RQ's ``result_ttl=0``), the worker idle."""
    job.ended_at = now()
    job._status = JobStatus.FINISHED
    assert job.started_at is not None
    with rq_worker.connection.pipeline() as pipe:
        worker.jobs.push_onto(pipe, pushes)
        rq_worker.increment_successful_job_count(pipeline=pipe)
        rq_worker.increment_total_working_time(job.ended_at - job.started_at, pipe)
        execution.delete(job=job, pipeline=pipe)
        pipe.delete(
            job.key,
            job.dependents_key,
            job.dependencies_key,
            job.execution_registry.key,
            Result.get_key(job.id),
        )
        rq_worker.set_state(WorkerStatus.IDLE, pipeline=pipe)
        pipe.execute()
    rq_worker.executions.pop(execution.id, None)
    # RQ's own line for a finished job (`rq.worker`'s log, which `umevo worker` prints).
    rq_worker.log.info("Worker %s: %s: %s (%s)", rq_worker.name, job.origin, "Job OK", job.id)


def _push_now(rq_worker: BaseWorker, pushes: list[tuple[str, str]]) -> None:
    if not pushes:
        return
    with rq_worker.connection.pipeline() as pipe:
        worker.jobs.push_onto(pipe, pushes)
        pipe.execute()
    pushes.clear()
