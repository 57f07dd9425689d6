"""Evaluation tasks (batches of a generation), rejected worker results and quarantined
workers."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import (
    BindParameter,
    ColumnElement,
    Table,
    and_,
    bindparam,
    false,
    func,
    or_,
    select,
    update,
)

from server.storage import codec
from server.storage.errors import NotFound
from server.storage.models import (
    NAME_LENGTH,
    Base,
    QuarantinedRow,
    RejectedRow,
    TaskRow,
)
from server.storage.records import (
    REJECTION_KINDS,
    Dispatch,
    GenerationStatus,
    QuarantinedWorker,
    RejectedResult,
    RejectionTally,
    TaskKey,
    TaskRecord,
    TaskState,
    rejection_kind,
)
from server.storage.retry import retrying
from server.storage.sql._base import (
    SqlBase,
    check_page,
    experiment_row,
    rows_changed,
)

MAX_REASON_LENGTH = 4000
_TASKS: Table = Base.metadata.tables["evaluation_tasks"]
_GENERATIONS: Table = Base.metadata.tables["generations"]
_OF_GENERATION = (
    _GENERATIONS.c.experiment_id == bindparam("b_experiment_id"),
    _GENERATIONS.c.generation == bindparam("b_generation"),
)
_LOCK_GENERATION_STATUS = select(_GENERATIONS.c.status).where(*_OF_GENERATION).with_for_update()
_EVALUATING = (
    update(_GENERATIONS).where(*_OF_GENERATION).values(status=GenerationStatus.EVALUATING.value)
)


class TasksMixin(SqlBase):
    """Evaluation tasks (batches), rejected worker results and quarantined workers."""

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
                _TASKS.c.state == TaskState.PENDING.value,
                and_(_TASKS.c.state == TaskState.DISPATCHED.value, _TASKS.c.deadline < at),
            ),
        )

    def _tasks(self, experiment_id: str, generation: int, *criteria: Any) -> tuple[TaskRecord, ...]:
        query = (
            select(_TASKS)
            .where(_TASKS.c.experiment_id == experiment_id, _TASKS.c.generation == generation)
            .where(*criteria)
            .order_by(_TASKS.c.batch)
        )
        with self._read() as session:
            rows = session.connection().execute(query)
            return tuple(codec.task_record(row._mapping) for row in rows)

    def mark_dispatched(self, keys: Sequence[TaskKey], job_id: str, deadline: datetime) -> int:
        return self.mark_jobs_dispatched([Dispatch(key, job_id, deadline) for key in keys])

    def mark_jobs_dispatched(self, dispatches: Sequence[Dispatch]) -> int:
        checked = {
            Dispatch(
                d.key,
                codec.check_text(d.job_id, "job_id", NAME_LENGTH),
                codec.check_aware(d.deadline, "deadline"),
            )
            for d in dispatches
        }
        params: list[dict[str, Any]] = [
            {
                "b_experiment_id": d.key.experiment_id,
                "b_generation": d.key.generation,
                "b_batch": d.key.batch,
                "b_job_id": d.job_id,
                "b_deadline": d.deadline,
            }
            for d in sorted(checked)  # lock order: by task key
        ]
        if not params:
            return 0
        generations = sorted({(d.key.experiment_id, d.key.generation) for d in checked})
        return self._mark_jobs_dispatched(generations, params)

    @retrying
    def _mark_jobs_dispatched(
        self, generations: list[tuple[str, int]], params: list[dict[str, Any]]
    ) -> int:
        with self._write() as session:
            connection = session.connection()
            for experiment_id, generation in generations:  # lock order: generation, then tasks
                key = {"b_experiment_id": experiment_id, "b_generation": generation}
                status = connection.execute(_LOCK_GENERATION_STATUS, key).scalar()
                if status is None:
                    raise NotFound("generation", f"{experiment_id}/{generation}")
                if status == GenerationStatus.PENDING.value:
                    connection.execute(_EVALUATING, key)
            job_id: BindParameter[str] = bindparam("b_job_id")
            statement = (
                update(_TASKS)
                .where(
                    _TASKS.c.experiment_id == bindparam("b_experiment_id"),
                    _TASKS.c.generation == bindparam("b_generation"),
                    _TASKS.c.batch == bindparam("b_batch"),
                    _TASKS.c.state != TaskState.DONE.value,
                    or_(_TASKS.c.job_id.is_(None), _TASKS.c.job_id != job_id),
                )
                .values(
                    state=TaskState.DISPATCHED.value,
                    attempts=_TASKS.c.attempts + 1,
                    job_id=job_id,
                    deadline=bindparam("b_deadline"),
                )
            )
            return int(connection.execute(statement, params).rowcount)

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
            session.add(
                RejectedRow(
                    experiment_id=experiment_id,
                    generation=generation,
                    batch=batch,
                    attempt=attempt or 0,
                    kind=rejection_kind(reason),
                    reason=reason[:MAX_REASON_LENGTH],
                    worker=None if worker is None else worker[:NAME_LENGTH],
                    created_at=self._now(),
                )
            )
            return True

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
    def rejection_tallies(
        self, experiment_id: str, *, limit: int = 20
    ) -> tuple[int, tuple[RejectionTally, ...]]:
        check_page(limit, 0)
        per_worker = (
            select(RejectedRow.worker, func.count().label("n"))
            .where(RejectedRow.experiment_id == experiment_id)
            .group_by(RejectedRow.worker)
        )
        with self._read() as session:
            experiment_row(session, experiment_id)
            workers = session.scalar(select(func.count()).select_from(per_worker.subquery())) or 0
            top = session.execute(
                # Most refused first; by name among equals (None, a nameless result, first).
                per_worker.order_by(
                    func.count().desc(), RejectedRow.worker.is_not(None), RejectedRow.worker
                ).limit(limit)
            ).all()
            names = [row.worker for row in top]
            kinds: dict[str | None, dict[str, int]] = {name: {} for name in names}
            named = [name for name in names if name is not None]
            of_top: ColumnElement[bool] = RejectedRow.worker.in_(named) if named else false()
            if None in kinds:
                of_top = or_(of_top, RejectedRow.worker.is_(None))
            rows = session.execute(
                select(RejectedRow.worker, RejectedRow.kind, func.count())
                .where(RejectedRow.experiment_id == experiment_id, of_top)
                .group_by(RejectedRow.worker, RejectedRow.kind)
            ).all()
            for name, kind, count in rows:
                kinds[name][kind] = int(count)
        tallies = tuple(RejectionTally(name, tuple(sorted(kinds[name].items()))) for name in names)
        return int(workers), tallies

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
                .order_by(RejectedRow.id.desc())
                .limit(limit)
            )
            return tuple(codec.rejected_record(row) for row in rows)

    @retrying
    def count_rejected_total(self, *, reason_prefix: str | None = None) -> int:
        query = select(func.count()).select_from(RejectedRow)
        if reason_prefix is not None:
            query = query.where(RejectedRow.reason.startswith(reason_prefix, autoescape=True))
        with self._read() as session:
            return session.scalar(query) or 0

    @retrying
    def count_rejected_by_kind(self, experiment_id: str | None = None) -> dict[str, int]:
        query = select(RejectedRow.kind, func.count()).group_by(RejectedRow.kind)
        if experiment_id is not None:
            query = query.where(RejectedRow.experiment_id == experiment_id)
        with self._read() as session:
            if experiment_id is not None:
                experiment_row(session, experiment_id)
            found = {str(kind): int(count) for kind, count in session.execute(query)}
        return {kind: found.pop(kind, 0) for kind in REJECTION_KINDS} | found

    # -- quarantined workers -------------------------------------------------------------------

    @retrying
    def quarantine_worker(
        self, experiment_id: str, worker: str, generation: int, batch: int, reason: str
    ) -> bool:
        with self._write() as session:
            experiment_row(session, experiment_id)
            return self._insert_ignore(
                session,
                QuarantinedRow,
                {
                    "experiment_id": experiment_id,
                    "worker": worker[:NAME_LENGTH],
                    "generation": generation,
                    "batch": batch,
                    "reason": reason[:MAX_REASON_LENGTH],
                    "created_at": self._now(),
                },
            )

    @retrying
    def quarantined_workers(
        self, experiment_id: str | None = None, *, limit: int = 1000
    ) -> tuple[QuarantinedWorker, ...]:
        check_page(limit, 0)
        query = select(QuarantinedRow)
        if experiment_id is not None:
            query = query.where(QuarantinedRow.experiment_id == experiment_id)
        query = query.order_by(
            QuarantinedRow.created_at.desc(),
            QuarantinedRow.experiment_id,
            QuarantinedRow.worker,
        ).limit(limit)
        with self._read() as session:
            if experiment_id is not None:
                experiment_row(session, experiment_id)
            return tuple(codec.quarantined_record(row) for row in session.scalars(query))
