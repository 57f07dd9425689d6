"""The execution layer: how evaluation batches reach workers and results come back.

- ``messages``: the JSON messages (``EvaluationJob``, ``BatchResult``, ``BatchFailure``).
- ``validate``: ``validate_result``, the gate every untrusted worker result passes.
- ``base.Executor``: the interface the coordinator uses; ``LocalExecutor`` (a process pool
  or inline) and ``RQExecutor`` (RQ on Redis) implement it. ``make_executor`` picks one.
"""

from __future__ import annotations

from server.execution.base import Executor
from server.execution.errors import ExecutionError, InvalidResult
from server.execution.local import LocalExecutor
from server.execution.messages import (
    RESULTS_KEY,
    BatchFailure,
    BatchResult,
    EvaluationJob,
    IndividualResult,
)
from server.execution.rq_executor import RQExecutor
from server.execution.validate import claimed_job_id, validate_result

__all__ = [
    "RESULTS_KEY",
    "BatchFailure",
    "BatchResult",
    "EvaluationJob",
    "ExecutionError",
    "Executor",
    "IndividualResult",
    "InvalidResult",
    "LocalExecutor",
    "RQExecutor",
    "claimed_job_id",
    "make_executor",
    "validate_result",
]


def make_executor(
    redis_url: str | None, processes: int, queue: str = "umevo", nice: int = 0
) -> Executor:
    """An ``RQExecutor`` on ``redis_url`` and its RQ ``queue`` if a URL is given, else a
    ``LocalExecutor`` with ``processes`` processes (0 or 1: inline) at niceness ``nice``."""
    if redis_url:
        return RQExecutor(redis_url, queue=queue)
    return LocalExecutor(processes, nice=nice)
