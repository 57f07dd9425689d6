"""Evaluation tasks (batches of a generation) and rejected worker results."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import and_, func, or_, select, update

from server.storage import codec
from server.storage.models import (
    NAME_LENGTH,
    RejectedRow,
    TaskRow,
)
from server.storage.records import (
    GenerationStatus,
    RejectedResult,
    TaskKey,
    TaskRecord,
    TaskState,
)
from server.storage.retry import retrying
from server.storage.sql._base import (
    SqlBase,
    check_page,
    experiment_row,
    generation_row,
    rows_changed,
)

MAX_REASON_LENGTH = 4000


class TasksMixin(SqlBase):
    """Evaluation tasks (batches) and rejected worker results."""

    # -- evaluation tasks ----------------------------------------------------------------------

    @retrying
    def tasks_for_generation(self, experiment_id: str, generation: int) -> tuple[TaskRecord, ...]:
        return self._tasks(experiment_id, generation)

    @retrying
    def pending_or_expired_tasks(
        self, experiment_id: str, generation: int, now: datetime | None = None
    ) -> tuple[TaskRecord, ...]:
        at = self._now() if now is None else codec.check_aware(now, "now")
        return self._tasks(
            experiment_id,
            generation,
            or_(
                TaskRow.state == TaskState.PENDING.value,
                and_(TaskRow.state == TaskState.DISPATCHED.value, TaskRow.deadline < at),
            ),
        )

    def _tasks(self, experiment_id: str, generation: int, *criteria: Any) -> tuple[TaskRecord, ...]:
        with self._read() as session:
            rows = session.scalars(
                select(TaskRow)
                .where(
                    TaskRow.experiment_id == experiment_id,
                    TaskRow.generation == generation,
                    *criteria,
                )
                .order_by(TaskRow.batch)
            )
            return tuple(codec.task_record(row) for row in rows)

    @retrying
    def mark_dispatched(self, keys: Sequence[TaskKey], job_id: str, deadline: datetime) -> int:
        codec.check_text(job_id, "job_id", NAME_LENGTH)
        deadline = codec.check_aware(deadline, "deadline")
        count = 0
        with self._write() as session:
            generations = sorted({(key.experiment_id, key.generation) for key in keys})
            for experiment_id, generation in generations:  # lock order: generation, then tasks
                row = generation_row(session, experiment_id, generation, lock=True)
                if row.status == GenerationStatus.PENDING.value:
                    row.status = GenerationStatus.EVALUATING.value
            session.flush()
            for key in sorted(set(keys)):
                count += rows_changed(
                    session,
                    update(TaskRow)
                    .where(
                        TaskRow.experiment_id == key.experiment_id,
                        TaskRow.generation == key.generation,
                        TaskRow.batch == key.batch,
                        TaskRow.state != TaskState.DONE.value,
                        or_(TaskRow.job_id.is_(None), TaskRow.job_id != job_id),
                    )
                    .values(
                        state=TaskState.DISPATCHED.value,
                        attempts=TaskRow.attempts + 1,
                        job_id=job_id,
                        deadline=deadline,
                    ),
                )
        return count

    @retrying
    def extend_deadline(self, key: TaskKey, job_id: str, deadline: datetime) -> bool:
        deadline = codec.check_aware(deadline, "deadline")
        with self._write() as session:
            return bool(
                rows_changed(
                    session,
                    update(TaskRow)
                    .where(
                        TaskRow.experiment_id == key.experiment_id,
                        TaskRow.generation == key.generation,
                        TaskRow.batch == key.batch,
                        TaskRow.state == TaskState.DISPATCHED.value,
                        TaskRow.job_id == job_id,
                    )
                    .values(deadline=deadline),
                )
            )

    # -- rejected worker results ---------------------------------------------------------------

    @retrying
    def record_rejected(
        self,
        experiment_id: str,
        generation: int,
        batch: int,
        reason: str,
        *,
        worker: str | None = None,
    ) -> bool:
        with self._write() as session:
            experiment_row(session, experiment_id)
            attempt = session.scalar(
                select(TaskRow.attempts).where(
                    TaskRow.experiment_id == experiment_id,
                    TaskRow.generation == generation,
                    TaskRow.batch == batch,
                )
            )
            return self._insert_ignore(
                session,
                RejectedRow,
                {
                    "experiment_id": experiment_id,
                    "generation": generation,
                    "batch": batch,
                    "attempt": attempt or 0,
                    "reason": reason[:MAX_REASON_LENGTH],
                    "worker": worker,
                    "created_at": self._now(),
                },
            )

    @retrying
    def count_rejected(self, experiment_id: str, *, generation: int | None = None) -> int:
        query = select(func.count()).where(RejectedRow.experiment_id == experiment_id)
        if generation is not None:
            query = query.where(RejectedRow.generation == generation)
        with self._read() as session:
            count = session.scalar(query) or 0
            if not count:
                experiment_row(session, experiment_id)
            return count

    @retrying
    def rejected_results(
        self, experiment_id: str, *, limit: int = 100
    ) -> tuple[RejectedResult, ...]:
        check_page(limit, 0)
        with self._read() as session:
            experiment_row(session, experiment_id)
            rows = session.scalars(
                select(RejectedRow)
                .where(RejectedRow.experiment_id == experiment_id)
                .order_by(
                    RejectedRow.created_at.desc(),
                    RejectedRow.generation.desc(),
                    RejectedRow.batch.desc(),
                )
                .limit(limit)
            )
            return tuple(codec.rejected_record(row) for row in rows)
