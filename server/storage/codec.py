"""Conversions between Python values and column values, and from ORM rows to records."""

from __future__ import annotations

import json
import math
import secrets
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from typing import Any

import numpy as np
import numpy.typing as npt

from server.storage.errors import InvalidArgument
from server.storage.models import (
    QUANTILE_COLUMNS,
    ExperimentRow,
    GenerationRow,
    QuarantinedRow,
    RejectedRow,
    TaskRow,
)
from server.storage.records import (
    ExperimentRecord,
    ExperimentStatus,
    FloatArray,
    GenerationRecord,
    GenerationStatus,
    JSONValue,
    QuarantinedWorker,
    RejectedResult,
    TaskRecord,
    TaskState,
)

MAX_SEED = 2**63 - 1
_LITTLE_F8 = np.dtype("<f8")


def utcnow() -> datetime:
    return datetime.now(UTC)


def new_experiment_id() -> str:
    return "exp-" + secrets.token_hex(6)


# -- arrays ------------------------------------------------------------------------------------


def checked_chromosomes(chromosomes: npt.ArrayLike) -> FloatArray:
    """A read-only float64 copy of a finite 2-D array of chromosomes, one per row."""
    array = np.array(chromosomes, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise InvalidArgument(
            f"chromosomes has shape {array.shape}; expected (n_individuals, n_genes), both >= 1"
        )
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        raise InvalidArgument(
            f"chromosomes[{bad[0]}, {bad[1]}]={array[tuple(bad)]!r} is not finite; "
            "every gene must be a finite float"
        )
    array.flags.writeable = False
    return array


def floats_to_bytes(values: npt.ArrayLike | None) -> bytes | None:
    if values is None:
        return None
    return np.ascontiguousarray(np.asarray(values, dtype=np.float64).ravel(), _LITTLE_F8).tobytes()


def bytes_to_floats(data: bytes | None) -> FloatArray | None:
    """A read-only float64 array decoded from little-endian bytes."""
    if data is None:
        return None
    array = np.frombuffer(data, dtype=_LITTLE_F8).astype(np.float64, copy=False)
    array.flags.writeable = False
    return array


# -- JSON --------------------------------------------------------------------------------------


def _json_default(value: object) -> JSONValue:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


# One encoder for every call (what `json.dumps` with these options builds anew each time: a
# result's two small objects per individual paid more for that than for their encoding).
_CANONICAL = json.JSONEncoder(
    sort_keys=True, separators=(",", ":"), allow_nan=False, default=_json_default
)


def to_json(value: JSONValue, field: str) -> str:
    """Canonical JSON text (sorted keys, no NaN); numpy scalars and arrays become lists."""
    try:
        return _CANONICAL.encode(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgument(f"{field} cannot be stored as JSON: {exc}") from exc


def to_json_or_none(value: JSONValue, field: str) -> str | None:
    return None if value is None else to_json(value, field)


def from_json(text: str | None) -> JSONValue:
    return None if text is None else json.loads(text)


# -- validation --------------------------------------------------------------------------------


def check_seed(seed: int, field: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InvalidArgument(f"{field}={seed!r} must be an integer")
    if not 0 <= int(seed) <= MAX_SEED:
        raise InvalidArgument(f"{field}={seed} is outside 0..{MAX_SEED}; reduce it modulo 2**63")
    return int(seed)


def check_finite(value: float, field: str) -> float:
    if not math.isfinite(value):
        raise InvalidArgument(f"{field}={value!r} must be a finite number")
    return float(value)


def check_text(value: str, field: str, max_length: int, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or (not value and not allow_empty):
        raise InvalidArgument(f"{field}={value!r} must be a non-empty string")
    if len(value) > max_length:
        raise InvalidArgument(f"{field} has {len(value)} characters; the limit is {max_length}")
    return value


def check_aware(value: datetime, field: str) -> datetime:
    if value.tzinfo is None or value.utcoffset() is None:
        raise InvalidArgument(f"{field}={value!r} is naive; pass a timezone-aware UTC datetime")
    return value.astimezone(UTC)


# -- rows to records ---------------------------------------------------------------------------


def experiment_record(row: ExperimentRow) -> ExperimentRecord:
    return ExperimentRecord(
        id=row.id,
        name=row.name,
        spec=json.loads(row.spec),
        seed=row.seed,
        status=ExperimentStatus(row.status),
        created_at=row.created_at,
        updated_at=row.updated_at,
        started_at=row.started_at,
        finished_at=row.finished_at,
        current_generation=row.current_generation,
        best_fitness=row.best_fitness,
        best_generation=row.best_generation,
        best_individual=row.best_individual,
        error=row.error,
        owner=row.owner,
        ga_state=from_json(row.ga_state),
        lease_owner=row.lease_owner,
        lease_expires_at=row.lease_expires_at,
    )


def _reader(row: Any, orm_class: type) -> Callable[[str], Any]:
    """Read a field by name from an ORM row or from a Core result row's ``_mapping``."""
    if isinstance(row, orm_class):
        return lambda name: getattr(row, name)
    return lambda name: row[name]


def generation_record(row: GenerationRow | Mapping[Any, Any]) -> GenerationRecord:
    """The record of an ORM row or of a Core result row's ``_mapping``."""
    get = _reader(row, GenerationRow)
    return GenerationRecord(
        experiment_id=get("experiment_id"),
        generation=get("generation"),
        seed=get("seed"),
        status=GenerationStatus(get("status")),
        size=get("size"),
        evaluations=get("evaluations"),
        best=get("best"),
        mean=get("mean"),
        min=get("min"),
        std=get("std"),
        started_at=get("started_at"),
        finished_at=get("finished_at"),
        wall_s=get("wall_s"),
        quantiles=quantiles_of(get),
    )


def quantiles_of(get: Callable[[str], Any]) -> tuple[float, ...] | None:
    """The stored quantiles of a generation row, None unless all of them are stored."""
    values = tuple(get(name) for name in QUANTILE_COLUMNS)
    return None if any(v is None for v in values) else values


def quantile_columns(quantiles: tuple[float, ...] | None) -> dict[str, float | None]:
    """The generations columns to write for ``GenerationStats.quantiles``."""
    if quantiles is None:
        return dict.fromkeys(QUANTILE_COLUMNS)
    return dict(zip(QUANTILE_COLUMNS, quantiles, strict=True))


def task_record(row: TaskRow | Mapping[Any, Any]) -> TaskRecord:
    """The record of an ORM row or of a Core result row's ``_mapping``."""
    get = _reader(row, TaskRow)
    return TaskRecord(
        experiment_id=get("experiment_id"),
        generation=get("generation"),
        batch=get("batch"),
        first_index=get("first_index"),
        stop_index=get("stop_index"),
        state=TaskState(get("state")),
        attempts=get("attempts"),
        deadline=get("deadline"),
        worker=get("worker"),
        job_id=get("job_id"),
    )


def rejected_record(row: RejectedRow) -> RejectedResult:
    return RejectedResult(
        experiment_id=row.experiment_id,
        generation=row.generation,
        batch=row.batch,
        attempt=row.attempt,
        reason=row.reason,
        worker=row.worker,
        created_at=row.created_at,
        kind=row.kind,
    )


def quarantined_record(row: QuarantinedRow) -> QuarantinedWorker:
    return QuarantinedWorker(
        experiment_id=row.experiment_id,
        worker=row.worker,
        generation=row.generation,
        batch=row.batch,
        reason=row.reason,
        created_at=row.created_at,
    )
