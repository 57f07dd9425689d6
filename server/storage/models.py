"""SQLAlchemy ORM models: the description of the tables, used by queries and to check migrations.

The schema itself is created only by the Alembic migrations in ``migrations/``; a test compares
these models with the migrated database. Change both together (``docs/STORAGE.md``).
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Dialect,
    Double,
    ForeignKey,
    ForeignKeyConstraint,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    TypeDecorator,
    false,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

from server.storage.records import ExperimentStatus, GenerationStatus, TaskState

# Named constraints are required for Alembic batch mode (SQLite table rebuilds) to drop them.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_N_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

ID_LENGTH = 64
NAME_LENGTH = 200
STATUS_LENGTH = 16
KIND_LENGTH = 32
#: The generations columns holding the fitness at records.QUANTILE_LEVELS, in that order.
QUANTILE_COLUMNS = ("p10", "p25", "p50", "p75", "p90")


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend.

    Postgres stores ``timestamptz``; SQLite has no time zones, so values are stored as naive UTC
    and given ``tzinfo=UTC`` back when read. Naive datetimes are refused on the way in.
    """

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None or value.utcoffset() is None:
            raise ValueError(f"naive datetime {value!r}; pass datetime.now(UTC) or similar")
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _one_of(column: str, values: type[ExperimentStatus | GenerationStatus | TaskState]) -> str:
    return f"{column} IN ({', '.join(repr(v.value) for v in values)})"


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class ExperimentRow(Base):
    __tablename__ = "experiments"
    __table_args__ = (
        CheckConstraint(_one_of("status", ExperimentStatus), name="status"),
        Index("ix_experiments_status_created_at", "status", "created_at"),
        Index("ix_experiments_owner_created_at", "owner", "created_at"),
        Index("ix_experiments_created_at", "created_at"),
    )

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    spec: Mapped[str] = mapped_column(Text)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(STATUS_LENGTH))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime())
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    current_generation: Mapped[int] = mapped_column(Integer)
    best_fitness: Mapped[float | None] = mapped_column(Double())
    best_generation: Mapped[int | None] = mapped_column(Integer)
    best_individual: Mapped[int | None] = mapped_column(Integer)
    error: Mapped[str | None] = mapped_column(Text)
    owner: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    ga_state: Mapped[str | None] = mapped_column(Text)
    lease_owner: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime())


class GenerationRow(Base):
    __tablename__ = "generations"
    __table_args__ = (CheckConstraint(_one_of("status", GenerationStatus), name="status"),)

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(STATUS_LENGTH))
    size: Mapped[int] = mapped_column(Integer)
    evaluations: Mapped[int] = mapped_column(Integer)
    best: Mapped[float | None] = mapped_column(Double())
    mean: Mapped[float | None] = mapped_column(Double())
    min: Mapped[float | None] = mapped_column(Double())
    std: Mapped[float | None] = mapped_column(Double())
    started_at: Mapped[datetime] = mapped_column(UTCDateTime())
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    wall_s: Mapped[float | None] = mapped_column(Double())
    # The fitness percentiles of records.QUANTILE_LEVELS (migration 0002).
    p10: Mapped[float | None] = mapped_column(Double())
    p25: Mapped[float | None] = mapped_column(Double())
    p50: Mapped[float | None] = mapped_column(Double())
    p75: Mapped[float | None] = mapped_column(Double())
    p90: Mapped[float | None] = mapped_column(Double())
    # Which individuals have a stored result: one bit each, numpy.packbits order (0005).
    evaluated: Mapped[bytes] = mapped_column(LargeBinary)


def _generation_fk() -> ForeignKeyConstraint:
    return ForeignKeyConstraint(
        ["experiment_id", "generation"], ["generations.experiment_id", "generations.generation"]
    )


class PopulationRow(Base):
    """A generation's chromosomes in one byte string (``server.storage.population_codec``),
    coded against the chromosomes of generation ``reference`` (None: on its own)."""

    __tablename__ = "populations"
    __table_args__ = (_generation_fk(),)

    experiment_id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    reference: Mapped[int | None] = mapped_column(Integer)
    checksum: Mapped[int] = mapped_column(BigInteger)  # zlib.crc32 of data
    data: Mapped[bytes] = mapped_column(LargeBinary)


class ResultChunkRow(Base):
    """The results one write stored (``server.storage.result_codec``): ``count`` individuals
    of the generation, the lowest of them ``first_index`` (each index is in one chunk)."""

    __tablename__ = "result_chunks"
    __table_args__ = (_generation_fk(),)

    experiment_id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    first_index: Mapped[int] = mapped_column(Integer, primary_key=True)
    count: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    # None only for results migrated from a database that did not record the time.
    evaluated_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    worker: Mapped[str | None] = mapped_column(String(NAME_LENGTH))


class TaskRow(Base):
    __tablename__ = "evaluation_tasks"
    __table_args__ = (
        _generation_fk(),
        CheckConstraint(_one_of("state", TaskState), name="state"),
        CheckConstraint("first_index >= 0 AND stop_index > first_index", name="index_range"),
        Index("ix_evaluation_tasks_state_deadline", "state", "deadline"),
    )

    experiment_id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    batch: Mapped[int] = mapped_column(Integer, primary_key=True)
    first_index: Mapped[int] = mapped_column(Integer)
    stop_index: Mapped[int] = mapped_column(Integer)
    state: Mapped[str] = mapped_column(String(STATUS_LENGTH))
    attempts: Mapped[int] = mapped_column(Integer)
    deadline: Mapped[datetime | None] = mapped_column(UTCDateTime())
    worker: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    job_id: Mapped[str | None] = mapped_column(String(NAME_LENGTH))


class RejectedRow(Base):
    """One row per refused worker result: twenty forgeries for one batch are twenty rows."""

    __tablename__ = "rejected_results"
    __table_args__ = (
        Index("ix_rejected_results_experiment_id_generation", "experiment_id", "generation"),
        Index("ix_rejected_results_kind", "kind"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    experiment_id: Mapped[str] = mapped_column(String(ID_LENGTH), ForeignKey("experiments.id"))
    generation: Mapped[int] = mapped_column(Integer)
    batch: Mapped[int] = mapped_column(Integer)
    attempt: Mapped[int] = mapped_column(Integer)
    kind: Mapped[str] = mapped_column(String(KIND_LENGTH))
    reason: Mapped[str] = mapped_column(Text)
    worker: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())


class QuarantinedRow(Base):
    """One row per worker quarantined for an experiment (the first disproved result wins)."""

    __tablename__ = "quarantined_workers"

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    worker: Mapped[str] = mapped_column(String(NAME_LENGTH), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer)
    batch: Mapped[int] = mapped_column(Integer)
    reason: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())


class WorkerIdentityRow(Base):
    """A worker credential issued by an operator (migration 0008)."""

    __tablename__ = "worker_identities"

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH), unique=True)
    secret: Mapped[str] = mapped_column(String(128))
    verify_key: Mapped[str] = mapped_column(String(128))
    verified_batches: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    quarantined_at: Mapped[datetime | None] = mapped_column(UTCDateTime())
    quarantine_reason: Mapped[str | None] = mapped_column(Text)


class ProvenanceRow(Base):
    """A batch result an identity delivered with values stored unverified (migration 0008)."""

    __tablename__ = "result_provenance"

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    batch: Mapped[int] = mapped_column(Integer, primary_key=True)
    identity_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("worker_identities.id"), primary_key=True
    )
    unverified: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())


class RollbackRow(Base):
    """An experiment sent back to an earlier generation (migration 0008)."""

    __tablename__ = "experiment_rollbacks"

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    epoch: Mapped[int] = mapped_column(Integer, primary_key=True)
    from_generation: Mapped[int] = mapped_column(Integer)
    reached_generation: Mapped[int] = mapped_column(Integer)
    identity: Mapped[str] = mapped_column(String(NAME_LENGTH))
    reason: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    # The experiment had completed and was reopened to compute those generations again
    # (migration 0010).
    reopened: Mapped[bool] = mapped_column(Boolean, server_default=false())


class RejectionOverflowRow(Base):
    """Refusals counted but not stored as rows of their own, past the caps on what one
    experiment and one worker name may store (migration 0010): per experiment, worker name
    (the name if it has rows stored, else ``""``: every other name) and kind."""

    __tablename__ = "rejection_overflow"

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    worker: Mapped[str] = mapped_column(String(NAME_LENGTH), primary_key=True)
    kind: Mapped[str] = mapped_column(String(KIND_LENGTH), primary_key=True)
    count: Mapped[int] = mapped_column(Integer)


# -- sweeps, tags, notes and archiving (migration 0006) ----------------------------------------

TAG_LENGTH = 64


class GroupRow(Base):
    """A group of experiments submitted together: a sweep's grid of configurations x seeds."""

    __tablename__ = "experiment_groups"
    __table_args__ = (Index("ix_experiment_groups_created_at", "created_at"),)

    id: Mapped[str] = mapped_column(String(ID_LENGTH), primary_key=True)
    name: Mapped[str] = mapped_column(String(NAME_LENGTH))
    owner: Mapped[str | None] = mapped_column(String(NAME_LENGTH))
    definition: Mapped[str] = mapped_column(Text)  # JSON: the base spec, the grid and the seeds
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())


class GroupMemberRow(Base):
    """One experiment of a group: its place, its configuration (JSON) and its seed."""

    __tablename__ = "group_members"

    group_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiment_groups.id"), primary_key=True
    )
    position: Mapped[int] = mapped_column(Integer, primary_key=True)
    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), unique=True
    )
    configuration: Mapped[str] = mapped_column(Text)  # JSON: {dotted field: value}
    seed: Mapped[int] = mapped_column(BigInteger)


class LabelRow(Base):
    """What a person wrote on an experiment: a note, and whether it is archived (hidden from
    the default list)."""

    __tablename__ = "experiment_labels"

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    note: Mapped[str | None] = mapped_column(Text)
    archived_at: Mapped[datetime | None] = mapped_column(UTCDateTime())


class TagRow(Base):
    __tablename__ = "experiment_tags"
    __table_args__ = (Index("ix_experiment_tags_tag", "tag"),)

    experiment_id: Mapped[str] = mapped_column(
        String(ID_LENGTH), ForeignKey("experiments.id"), primary_key=True
    )
    tag: Mapped[str] = mapped_column(String(TAG_LENGTH), primary_key=True)
