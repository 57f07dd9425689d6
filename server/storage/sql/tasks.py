"""Evaluation tasks (batches of a generation), rejected worker results and quarantined
workers."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import (
    BindParameter,
    Table,
    and_,
    bindparam,
    false,
    func,
    or_,
    select,
    update,
)
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert

from server.storage import codec
from server.storage.errors import NotFound
from server.storage.models import (
    NAME_LENGTH,
    Base,
    QuarantinedRow,
    RejectedRow,
    RejectionOverflowRow,
    TaskRow,
)
from server.storage.records import (
    QUARANTINED_WORKER,
    REJECTION_KINDS,
    VERIFICATION_FAILED,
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
_OVERFLOW: Table = Base.metadata.tables["rejection_overflow"]


def _count_overflow(session: Any, experiment_id: str, worker: str, kind: str) -> None:
    """One more refusal past the caps, counted under (experiment, worker, kind)."""
    connection = session.connection()
    insert = pg_insert if connection.dialect.name == "postgresql" else sqlite_insert
    statement = insert(_OVERFLOW).values(
        experiment_id=experiment_id, worker=worker, kind=kind, count=1
    )
    connection.execute(
        statement.on_conflict_do_update(
            index_elements=["experiment_id", "worker", "kind"],
            set_={"count": _OVERFLOW.c.count + 1},
        )
    )


def _overflow_total(session: Any, experiment_id: str) -> int:
    return int(
        session.scalar(
            select(func.coalesce(func.sum(RejectionOverflowRow.count), 0)).where(
                RejectionOverflowRow.experiment_id == experiment_id
            )
        )
        or 0
    )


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

    #: The most refusals of one experiment stored as rows of their own, and of one worker
    #: name in it; past them a refusal only moves a counter (`RejectionOverflowRow`), so a
    #: hostile worker cannot make the server store a row per result it pushes.
    rejected_rows_per_experiment = 1000
    rejected_rows_per_worker = 100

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
        name = None if worker is None else worker[:NAME_LENGTH]
        kind = rejection_kind(reason)
        with self._write() as session:
            experiment_row(session, experiment_id)
            of_experiment = RejectedRow.experiment_id == experiment_id
            of_worker = RejectedRow.worker.is_(None) if name is None else RejectedRow.worker == name
            stored, by_worker = session.execute(
                select(func.count(), func.count().filter(of_worker)).where(of_experiment)
            ).one()
            if stored >= self.rejected_rows_per_experiment or (
                by_worker >= self.rejected_rows_per_worker
            ):
                # Counted under the name if it has rows (it is in the tallies), else with
                # every other name past the cap, and nameless results, under "".
                key = name if by_worker and name is not None else ""
                _count_overflow(session, experiment_id, key, kind)
                return True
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
                    kind=kind,
                    reason=reason[:MAX_REASON_LENGTH],
                    worker=name,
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
            if generation is None:
                count += _overflow_total(session, experiment_id)
            if not count:
                experiment_row(session, experiment_id)
            return count

    @retrying
    def count_rejected_unstored(self, experiment_id: str) -> int:
        with self._read() as session:
            experiment_row(session, experiment_id)
            return _overflow_total(session, experiment_id)

    @retrying
    def rejection_tallies(
        self, experiment_id: str, *, limit: int = 20
    ) -> tuple[int, tuple[RejectionTally, ...]]:
        check_page(limit, 0)
        with self._read() as session:
            experiment_row(session, experiment_id)
            kinds: dict[str | None, dict[str, int]] = {}
            stored = session.execute(
                select(RejectedRow.worker, RejectedRow.kind, func.count())
                .where(RejectedRow.experiment_id == experiment_id)
                .group_by(RejectedRow.worker, RejectedRow.kind)
            ).all()
            for name, kind, count in stored:
                kinds.setdefault(name, {})[kind] = int(count)
            workers = len(kinds)
            # Past the caps: under their names, or (""; shown as None) every other name.
            for key, kind, count in session.execute(
                select(
                    RejectionOverflowRow.worker,
                    RejectionOverflowRow.kind,
                    RejectionOverflowRow.count,
                ).where(RejectionOverflowRow.experiment_id == experiment_id)
            ):
                by_kind = kinds.setdefault(key or None, {})
                by_kind[kind] = by_kind.get(kind, 0) + int(count)
        # The rows per experiment are bounded (`rejected_rows_per_experiment`), so are these.
        tallies = [RejectionTally(name, tuple(sorted(k.items()))) for name, k in kinds.items()]
        # Most refused first; by name among equals (None first).
        tallies.sort(key=lambda t: (-t.total, t.worker is not None, t.worker or ""))
        return workers, tuple(tallies[:limit])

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
        overflow = select(func.coalesce(func.sum(RejectionOverflowRow.count), 0))
        if reason_prefix is not None:
            query = query.where(RejectedRow.reason.startswith(reason_prefix, autoescape=True))
            # Past the caps only the kind is kept: counted where the prefix names a kind.
            kind = rejection_kind(reason_prefix)
            exact = {"verification": VERIFICATION_FAILED, "quarantined": QUARANTINED_WORKER}.get(
                kind
            ) == reason_prefix
            overflow = overflow.where(RejectionOverflowRow.kind == kind if exact else false())
        with self._read() as session:
            return int(session.scalar(query) or 0) + int(session.scalar(overflow) or 0)

    @retrying
    def count_rejected_by_kind(self, experiment_id: str | None = None) -> dict[str, int]:
        query = select(RejectedRow.kind, func.count()).group_by(RejectedRow.kind)
        if experiment_id is not None:
            query = query.where(RejectedRow.experiment_id == experiment_id)
        overflow = select(RejectionOverflowRow.kind, func.sum(RejectionOverflowRow.count)).group_by(
            RejectionOverflowRow.kind
        )
        if experiment_id is not None:
            overflow = overflow.where(RejectionOverflowRow.experiment_id == experiment_id)
        with self._read() as session:
            if experiment_id is not None:
                experiment_row(session, experiment_id)
            found = {str(kind): int(count) for kind, count in session.execute(query)}
            for kind, count in session.execute(overflow):
                found[str(kind)] = found.get(str(kind), 0) + int(count)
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
