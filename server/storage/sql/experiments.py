"""Experiments and coordinator leases."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import timedelta
from typing import Any

from sqlalchemy import func, select, update

from server.storage import codec
from server.storage.errors import Conflict, InvalidArgument, InvalidTransition
from server.storage.models import (
    ID_LENGTH,
    NAME_LENGTH,
    ExperimentRow,
)
from server.storage.records import (
    ACTIVE_STATUSES,
    ExperimentPage,
    ExperimentRecord,
    ExperimentStatus,
    JSONValue,
    check_transition,
)
from server.storage.retry import retrying
from server.storage.sql._base import (
    SqlBase,
    check_page,
    experiment_row,
    lease_available,
    rows_changed,
)
from server.storage.sql.labels import label_filters

_S = ExperimentStatus
#: The moves `extend_experiment` makes (the lifecycle's `set_status` never leaves a final one).
EXTEND_TARGETS: Mapping[ExperimentStatus, tuple[ExperimentStatus, ...]] = {
    _S.COMPLETED: (_S.RUNNING,),
    _S.CANCELLED: (_S.RUNNING,),
    _S.PAUSED: (_S.RUNNING, _S.PAUSED),
}


class ExperimentsMixin(SqlBase):
    """Experiments: creation, listing, status lifecycle and coordinator leases."""

    # -- experiments ---------------------------------------------------------------------------

    def create_experiment(
        self,
        spec: Mapping[str, JSONValue],
        seed: int,
        name: str,
        owner: str | None = None,
        *,
        experiment_id: str | None = None,
    ) -> ExperimentRecord:
        if not isinstance(spec, Mapping):
            raise InvalidArgument(f"spec must be a mapping, not {type(spec).__name__}")
        values = {
            # The id is chosen before the (retried) transaction, so a retry cannot duplicate.
            "id": codec.check_text(experiment_id or codec.new_experiment_id(), "id", ID_LENGTH),
            "name": codec.check_text(name, "name", NAME_LENGTH),
            "spec": codec.to_json(dict(spec), "spec"),
            "seed": codec.check_seed(seed),
            "owner": None if owner is None else codec.check_text(owner, "owner", NAME_LENGTH),
        }
        return self._create_experiment(values)

    @retrying
    def _create_experiment(self, values: dict[str, Any]) -> ExperimentRecord:
        with self._write() as session:
            now = self._now()
            row = {
                **values,
                "status": ExperimentStatus.QUEUED.value,
                "created_at": now,
                "updated_at": now,
                "current_generation": 0,
            }
            self._insert_ignore(session, ExperimentRow, row)
            stored = session.get_one(ExperimentRow, values["id"])
            if any(getattr(stored, key) != value for key, value in values.items()):
                raise Conflict(
                    f"experiment {values['id']!r} already exists with a different spec, seed, "
                    "name or owner; choose another id"
                )
            return codec.experiment_record(stored)

    @retrying
    def get_experiment(self, experiment_id: str) -> ExperimentRecord:
        with self._read() as session:
            return codec.experiment_record(experiment_row(session, experiment_id))

    @retrying
    def list_experiments(
        self,
        *,
        status: ExperimentStatus | None = None,
        owner: str | None = None,
        limit: int = 50,
        offset: int = 0,
        archived: bool | None = None,
        tag: str | None = None,
        group_id: str | None = None,
    ) -> ExperimentPage:
        check_page(limit, offset)
        query = select(ExperimentRow).where(*label_filters(archived, tag, group_id))
        if status is not None:
            query = query.where(ExperimentRow.status == ExperimentStatus(status).value)
        if owner is not None:
            query = query.where(ExperimentRow.owner == owner)
        with self._read() as session:
            total = session.scalar(select(func.count()).select_from(query.subquery())) or 0
            rows = session.scalars(
                query.order_by(ExperimentRow.created_at.desc(), ExperimentRow.id.desc())
                .limit(limit)
                .offset(offset)
            )
            items = tuple(codec.experiment_record(row) for row in rows)
        return ExperimentPage(items=items, total=total, limit=limit, offset=offset)

    @retrying
    def set_status(
        self, experiment_id: str, status: ExperimentStatus, *, error: str | None = None
    ) -> ExperimentRecord:
        new = ExperimentStatus(status)
        with self._write() as session:
            row = experiment_row(session, experiment_id, lock=True)
            current = ExperimentStatus(row.status)
            check_transition(experiment_id, current, new)
            if new == current and error is None:
                return codec.experiment_record(row)
            now = self._now()
            row.status = new.value
            row.updated_at = now
            if error is not None:
                row.error = error
            if new == ExperimentStatus.RUNNING and row.started_at is None:
                row.started_at = now
            if new.is_final and row.finished_at is None:
                row.finished_at = now
            session.flush()
            return codec.experiment_record(row)

    def extend_experiment(
        self,
        experiment_id: str,
        *,
        expected_spec: Mapping[str, JSONValue],
        spec: Mapping[str, JSONValue],
        ga_state: Mapping[str, JSONValue] | None,
        status: ExperimentStatus,
    ) -> ExperimentRecord:
        for name, value in (("expected_spec", expected_spec), ("spec", spec)):
            if not isinstance(value, Mapping):
                raise InvalidArgument(f"{name} must be a mapping, not {type(value).__name__}")
        return self._extend_experiment(
            experiment_id,
            codec.to_json(dict(expected_spec), "expected_spec"),
            codec.to_json(dict(spec), "spec"),
            codec.to_json_or_none(None if ga_state is None else dict(ga_state), "ga_state"),
            ExperimentStatus(status),
        )

    @retrying
    def _extend_experiment(
        self, experiment_id: str, expected: str, spec: str, ga_state: str | None, new: Any
    ) -> ExperimentRecord:
        with self._write() as session:
            row = experiment_row(session, experiment_id, lock=True)
            current = ExperimentStatus(row.status)
            if row.spec == spec and current == new:
                return codec.experiment_record(row)  # done already: a retry
            if new not in EXTEND_TARGETS.get(current, ()):
                raise InvalidTransition(
                    experiment_id,
                    current.value,
                    new.value,
                    "only a completed, cancelled or paused experiment can be given more "
                    "generations",
                )
            if row.spec != expected:
                raise Conflict(
                    f"experiment {experiment_id!r} was changed since it was read (its spec is "
                    "no longer the one this extension started from); read it and try again"
                )
            row.spec = spec
            row.ga_state = ga_state
            row.status = new.value
            row.finished_at = None
            row.updated_at = self._now()
            session.flush()
            return codec.experiment_record(row)

    # -- leases --------------------------------------------------------------------------------

    @retrying
    def acquire_lease(self, experiment_id: str, owner: str, ttl_s: float) -> bool:
        codec.check_text(owner, "owner", NAME_LENGTH)
        if not ttl_s > 0:
            raise InvalidArgument(f"ttl_s={ttl_s!r} must be a positive number of seconds")
        with self._write() as session:
            now = self._now()
            taken = rows_changed(
                session,
                update(ExperimentRow)
                .where(ExperimentRow.id == experiment_id, lease_available(owner, now))
                .values(lease_owner=owner, lease_expires_at=now + timedelta(seconds=ttl_s)),
            )
            if taken == 1:
                return True
            experiment_row(session, experiment_id)  # NotFound, or held by someone else
            return False

    @retrying
    def release_lease(self, experiment_id: str, owner: str) -> bool:
        with self._write() as session:
            released = rows_changed(
                session,
                update(ExperimentRow)
                .where(ExperimentRow.id == experiment_id, ExperimentRow.lease_owner == owner)
                .values(lease_owner=None, lease_expires_at=None),
            )
            return released == 1

    @retrying
    def take_over_leases(
        self, previous_owners: Sequence[str], owner: str, ttl_s: float
    ) -> tuple[str, ...]:
        codec.check_text(owner, "owner", NAME_LENGTH)
        if not ttl_s > 0:
            raise InvalidArgument(f"ttl_s={ttl_s!r} must be a positive number of seconds")
        previous = [p for p in dict.fromkeys(previous_owners) if p != owner]
        if not previous:
            return ()
        with self._write() as session:
            now = self._now()
            taken = session.scalars(
                update(ExperimentRow)
                .where(ExperimentRow.lease_owner.in_(previous))
                .values(lease_owner=owner, lease_expires_at=now + timedelta(seconds=ttl_s))
                .returning(ExperimentRow.id)
            )
            return tuple(sorted(taken))

    @retrying
    def experiments_needing_work(
        self, owner: str, *, limit: int = 100
    ) -> tuple[ExperimentRecord, ...]:
        check_page(limit, 0)
        with self._read() as session:
            rows = session.scalars(
                select(ExperimentRow)
                .where(
                    ExperimentRow.status.in_([s.value for s in ACTIVE_STATUSES]),
                    lease_available(owner, self._now()),
                )
                .order_by(ExperimentRow.created_at, ExperimentRow.id)
                .limit(limit)
            )
            return tuple(codec.experiment_record(row) for row in rows)
