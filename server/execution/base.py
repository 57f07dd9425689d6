"""The executor interface: how the coordinator hands evaluation batches to workers.

An executor moves messages; it does not judge them. ``poll`` returns what arrived exactly as it
arrived (a decoded JSON value, or the raw bytes when they are not JSON or too large to decode),
and the coordinator checks each one with ``server.execution.validate.validate_result``.
Delivery is at least once: the same result may arrive twice, and a job may produce nothing
(its worker died), so the coordinator keeps deadlines and dispatches again with
``attempt + 1``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from server.execution.messages import EvaluationJob


class Executor(Protocol):
    """An executor may also offer ``submit_many(jobs)``: the jobs submitted together, as
    ``submit`` would one by one (`RQExecutor`: one Redis pipeline); the coordinator uses it
    for a generation's jobs where it exists."""

    def submit(self, job: EvaluationJob) -> None:
        """Queue ``job`` and return at once; resubmitting a job id still pending is a no-op."""
        ...

    def poll(self, timeout_s: float) -> list[object]:
        """Raw results that arrived, waiting up to ``timeout_s`` for the first one.

        ``LocalExecutor`` returns ``[]`` at once when nothing is in flight; ``RQExecutor``
        always waits, since any worker may still answer.
        """
        ...

    def queue_depth(self) -> int:
        """Jobs submitted and not yet started (RQ) or not yet finished (local)."""
        ...

    def is_waiting(self, job_id: str) -> bool:
        """Whether the job is still queued, not started: overdue only because of a backlog."""
        ...

    def parallelism(self) -> int:
        """How many jobs can run at once now (local processes, live RQ workers); at least 1."""
        ...

    def jobs_held_by(self, worker: str) -> list[str]:
        """Ids of the jobs that the worker whose results carry the name ``worker``
        (``hostname:pid``) is running now, as far as the executor can tell."""
        ...

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        """Those of ``job_ids`` (submitted, not yet answered) whose result will never come,
        as far as the executor knows now: RQ, jobs started by a worker whose heartbeat lapsed;
        local, jobs this executor was never given (an earlier process's pool died with it)."""
        ...

    def close(self) -> None:
        """Release processes and connections; the executor is unusable afterwards."""
        ...
