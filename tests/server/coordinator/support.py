"""An executor for coordinator tests: each job runs in this process when it is submitted, and
its results wait in an outbox until the coordinator polls. Subclasses decide what goes in."""

from __future__ import annotations

from collections.abc import Sequence

from server.execution.messages import EvaluationJob


class InProcessExecutor:
    def __init__(self) -> None:
        self.outbox: list[object] = []

    def submit(self, job: EvaluationJob) -> None:
        raise NotImplementedError

    def poll(self, timeout_s: float) -> list[object]:
        delivered, self.outbox = self.outbox, []
        return delivered

    def queue_depth(self) -> int:
        return len(self.outbox)

    def is_waiting(self, job_id: str) -> bool:
        return False

    def parallelism(self) -> int:
        return 2

    def jobs_held_by(self, worker: str) -> list[str]:
        return []

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        return []

    def close(self) -> None:
        pass
