"""Worker identities, the provenance of results stored unverified, and rollbacks.

A rollback is the one write of the storage that deletes: the generations it sends an
experiment back over are computed again, so their rows go (every table keyed by experiment and
generation, except the history of refusals and quarantines), and the rollback itself is kept.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from sqlalchemy import Table, bindparam, delete, func, select, update
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.exc import IntegrityError

from server.storage import codec
from server.storage.errors import Conflict, NotFound
from server.storage.models import (
    NAME_LENGTH,
    Base,
    ExperimentRow,
    ProvenanceRow,
    RollbackRow,
    WorkerIdentityRow,
)
from server.storage.records import BestSoFar, ExperimentStatus, JSONValue
from server.storage.retry import retrying
from server.storage.sql._base import SqlBase, experiment_row, rows_changed
from server.storage.trust_records import Rollback, Taint, WorkerIdentity

MAX_REASON_LENGTH = 4000
_IDENTITIES: Table = Base.metadata.tables["worker_identities"]
_PROVENANCE: Table = Base.metadata.tables["result_provenance"]
_MORE_VERIFIED = (
    update(_IDENTITIES)
    .where(_IDENTITIES.c.id == bindparam("b_id"))
    .values(verified_batches=_IDENTITIES.c.verified_batches + bindparam("b_batches"))
)
# Kept through a rollback: what was refused and who was quarantined stays on record.
_HISTORY = frozenset({"rejected_results", "quarantined_workers", "experiment_rollbacks"})


def _generation_tables() -> list[Table]:
    """Tables keyed by (experiment, generation) whose rows a rollback deletes, dependents
    first (so foreign keys hold at every statement)."""
    return [
        table
        for table in reversed(Base.metadata.sorted_tables)
        if {"experiment_id", "generation"} <= set(table.c.keys()) and table.name not in _HISTORY
    ]


def _identity(row: WorkerIdentityRow) -> WorkerIdentity:
    return WorkerIdentity(
        id=row.id,
        name=row.name,
        created_at=row.created_at,
        secret=row.secret,
        verify_key=row.verify_key,
        verified_batches=row.verified_batches,
        revoked_at=row.revoked_at,
        quarantined_at=row.quarantined_at,
        quarantine_reason=row.quarantine_reason,
    )


def _rollback(row: RollbackRow) -> Rollback:
    return Rollback(
        experiment_id=row.experiment_id,
        epoch=row.epoch,
        from_generation=row.from_generation,
        reached_generation=row.reached_generation,
        identity=row.identity,
        reason=row.reason,
        created_at=row.created_at,
        reopened=bool(row.reopened),
    )


class IdentitiesMixin(SqlBase):
    """Worker identities, result provenance and rollbacks (see the module docstring)."""

    # -- worker identities ---------------------------------------------------------------------

    @retrying
    def add_worker_identity(
        self, identity_id: str, name: str, secret: str, verify_key: str
    ) -> WorkerIdentity:
        with self._write() as session:
            if session.scalar(select(WorkerIdentityRow).where(WorkerIdentityRow.name == name)):
                raise Conflict(
                    f"a worker identity named {name!r} exists already (revoked or not); "
                    "choose another name"
                )
            row = WorkerIdentityRow(
                id=identity_id,
                name=codec.check_text(name, "name", NAME_LENGTH),
                secret=secret,
                verify_key=verify_key,
                verified_batches=0,
                created_at=self._now(),
            )
            session.add(row)
            try:
                session.flush()
            except IntegrityError:
                raise Conflict(f"a worker identity {identity_id!r} or {name!r} exists") from None
            return _identity(row)

    @retrying
    def worker_identities(self) -> tuple[WorkerIdentity, ...]:
        with self._read() as session:
            rows = session.scalars(
                select(WorkerIdentityRow).order_by(
                    WorkerIdentityRow.created_at, WorkerIdentityRow.name
                )
            )
            return tuple(_identity(row) for row in rows)

    @retrying
    def revoke_worker_identity(self, name: str) -> WorkerIdentity:
        with self._write() as session:
            row = session.scalar(select(WorkerIdentityRow).where(WorkerIdentityRow.name == name))
            if row is None:
                raise NotFound("worker identity", name)
            if row.revoked_at is None:
                row.revoked_at = self._now()
            return _identity(row)

    @retrying
    def quarantine_identity(self, identity_id: str, reason: str, *, trust_cap: int) -> bool:
        with self._write() as session:
            changed = rows_changed(
                session,
                update(WorkerIdentityRow)
                .where(
                    WorkerIdentityRow.id == identity_id,
                    WorkerIdentityRow.quarantined_at.is_(None),
                )
                .values(quarantined_at=self._now(), quarantine_reason=reason[:MAX_REASON_LENGTH]),
            )
            # After any mismatch every identity's record counts from the probation's end again.
            session.execute(
                update(WorkerIdentityRow)
                .where(WorkerIdentityRow.verified_batches > trust_cap)
                .values(verified_batches=trust_cap)
            )
            return bool(changed)

    def record_verified_batch(self, identity_id: str) -> None:
        self.record_provenance("", 0, [], verified={identity_id: 1})

    # -- provenance ----------------------------------------------------------------------------

    @retrying
    def record_provenance(
        self,
        experiment_id: str,
        generation: int,
        entries: Sequence[tuple[int, str, int]],
        *,
        verified: Mapping[str, int] | None = None,
    ) -> None:
        if not entries and not verified:
            return
        now = self._now()
        rows = [
            {
                "experiment_id": experiment_id,
                "generation": generation,
                "batch": batch,
                "identity_id": identity_id,
                "unverified": unverified,
                "created_at": now,
            }
            for batch, identity_id, unverified in entries
        ]
        # Core statements on a connection, one transaction: this is on a generation's path.
        with self._write_connection() as connection:
            if rows:
                insert = pg_insert if connection.dialect.name == "postgresql" else sqlite_insert
                connection.execute(insert(_PROVENANCE).values(rows).on_conflict_do_nothing())
            for identity_id, batches in sorted((verified or {}).items()):
                connection.execute(_MORE_VERIFIED, {"b_id": identity_id, "b_batches": batches})

    @retrying
    def tainted_generation(self, experiment_id: str) -> Taint | None:
        query = (
            select(
                ProvenanceRow.generation,
                WorkerIdentityRow.name,
                WorkerIdentityRow.quarantine_reason,
            )
            .join(WorkerIdentityRow, WorkerIdentityRow.id == ProvenanceRow.identity_id)
            .where(
                ProvenanceRow.experiment_id == experiment_id,
                WorkerIdentityRow.quarantined_at.is_not(None),
            )
            .order_by(ProvenanceRow.generation, WorkerIdentityRow.name)
            .limit(1)
        )
        with self._read() as session:
            row = session.execute(query).first()
        if row is None:
            return None
        return Taint(int(row[0]), str(row[1]), str(row[2] or ""))

    @retrying
    def tainted_completed(self, *, limit: int = 100) -> tuple[str, ...]:
        query = (
            select(ProvenanceRow.experiment_id)
            .join(WorkerIdentityRow, WorkerIdentityRow.id == ProvenanceRow.identity_id)
            .join(ExperimentRow, ExperimentRow.id == ProvenanceRow.experiment_id)
            .where(
                WorkerIdentityRow.quarantined_at.is_not(None),
                ExperimentRow.status == ExperimentStatus.COMPLETED.value,
            )
            .group_by(ProvenanceRow.experiment_id)
            .order_by(ProvenanceRow.experiment_id)
            .limit(limit)
        )
        with self._read() as session:
            return tuple(str(row) for row in session.scalars(query))

    # -- rollbacks -----------------------------------------------------------------------------

    @retrying
    def roll_back(
        self,
        experiment_id: str,
        from_generation: int,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
        identity: str,
        reason: str,
        *,
        reopen: bool = False,
    ) -> Rollback:
        state_json = codec.to_json(dict(ga_state), "ga_state")
        with self._write() as session:
            experiment = experiment_row(session, experiment_id, lock=True)
            if reopen and experiment.status != ExperimentStatus.COMPLETED.value:
                raise Conflict(
                    f"experiment {experiment_id} is {experiment.status}, not completed: only a "
                    "completed experiment is reopened by a rollback"
                )
            if experiment.current_generation < from_generation:
                raise Conflict(
                    f"experiment {experiment_id} is at generation "
                    f"{experiment.current_generation}, before {from_generation}"
                )
            epoch = (
                session.scalar(
                    select(func.max(RollbackRow.epoch)).where(
                        RollbackRow.experiment_id == experiment_id
                    )
                )
                or 0
            ) + 1
            reached = experiment.current_generation
            for table in _generation_tables():
                session.execute(
                    delete(table).where(
                        table.c.experiment_id == experiment_id,
                        table.c.generation >= from_generation,
                    )
                )
            experiment.current_generation = from_generation
            experiment.ga_state = state_json
            experiment.best_fitness = None if best is None else best.fitness
            experiment.best_generation = None if best is None else best.generation
            experiment.best_individual = None if best is None else best.index
            experiment.updated_at = self._now()
            if reopen:  # computed again from from_generation by whichever coordinator
                experiment.status = ExperimentStatus.QUEUED.value
                experiment.finished_at = None
                experiment.lease_owner = None
                experiment.lease_expires_at = None
            row = RollbackRow(
                experiment_id=experiment_id,
                epoch=epoch,
                from_generation=from_generation,
                reached_generation=reached,
                identity=identity[:NAME_LENGTH],
                reason=reason[:MAX_REASON_LENGTH],
                created_at=self._now(),
                reopened=reopen,
            )
            session.add(row)
            session.flush()
            return _rollback(row)

    @retrying
    def rollbacks(self, experiment_id: str) -> tuple[Rollback, ...]:
        with self._read() as session:
            rows = session.scalars(
                select(RollbackRow)
                .where(RollbackRow.experiment_id == experiment_id)
                .order_by(RollbackRow.epoch)
            )
            return tuple(_rollback(row) for row in rows)

    @retrying
    def rollback_epoch(self, experiment_id: str) -> int:
        with self._read() as session:
            return int(
                session.scalar(
                    select(func.max(RollbackRow.epoch)).where(
                        RollbackRow.experiment_id == experiment_id
                    )
                )
                or 0
            )
