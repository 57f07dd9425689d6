"""Persistent state of umevo: the storage contract, its SQL implementation and migrations.

Typical use::

    from server.storage import SqlStorage, migrate, sqlite_url_for

    url = sqlite_url_for(data_dir)
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
"""

from server.storage.base import Storage
from server.storage.engine import create_engine_for, sqlite_url_for
from server.storage.errors import (
    Conflict,
    DatabaseUnavailable,
    IncompleteGeneration,
    InvalidArgument,
    InvalidTransition,
    MigrationError,
    NotFound,
    SchemaNotReady,
    StorageError,
)
from server.storage.group_records import (
    ExperimentLabels,
    GroupMember,
    GroupPage,
    GroupRecord,
    MemberInput,
)
from server.storage.records import (
    QUANTILE_LEVELS,
    BestSoFar,
    Dispatch,
    EvaluationRecord,
    ExperimentPage,
    ExperimentRecord,
    ExperimentStatus,
    GenerationRecord,
    GenerationStats,
    GenerationStatus,
    IndividualRecord,
    NextGeneration,
    QuarantinedWorker,
    RejectedResult,
    RejectionTally,
    TaskKey,
    TaskRecord,
    TaskState,
    batch_bounds,
)
from server.storage.result_batch import ResultBatch
from server.storage.retry import retrying
from server.storage.sql import SqlStorage

__all__ = [
    "QUANTILE_LEVELS",
    "BestSoFar",
    "Conflict",
    "DatabaseUnavailable",
    "Dispatch",
    "EvaluationRecord",
    "ExperimentLabels",
    "ExperimentPage",
    "ExperimentRecord",
    "ExperimentStatus",
    "GenerationRecord",
    "GenerationStats",
    "GenerationStatus",
    "GroupMember",
    "GroupPage",
    "GroupRecord",
    "IncompleteGeneration",
    "IndividualRecord",
    "InvalidArgument",
    "InvalidTransition",
    "MemberInput",
    "MigrationError",
    "NextGeneration",
    "NotFound",
    "QuarantinedWorker",
    "RejectedResult",
    "RejectionTally",
    "ResultBatch",
    "SchemaNotReady",
    "SqlStorage",
    "Storage",
    "StorageError",
    "TaskKey",
    "TaskRecord",
    "TaskState",
    "batch_bounds",
    "create_engine_for",
    "retrying",
    "sqlite_url_for",
]
