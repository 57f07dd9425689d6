"""Immutable value objects the storage contract accepts and returns (never ORM rows).

Arrays inside records are read-only views; JSON-ish fields (``spec``, ``ga_state``,
``termination``, ``behaviour_share``) are fresh objects decoded per call, so mutating them
never changes what is stored.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np
import numpy.typing as npt

from server.storage.errors import InvalidArgument, InvalidTransition

#: Anything ``json.dumps`` accepts: dict, list, str, int, float, bool, None.
JSONValue = Any
FloatArray = npt.NDArray[np.float64]

#: The fitness quantiles stored per complete generation (besides its min and best), with
#: numpy's default (linear) interpolation: the 10th, 25th, 50th, 75th and 90th percentiles.
QUANTILE_LEVELS: tuple[float, ...] = (0.1, 0.25, 0.5, 0.75, 0.9)
_LEVELS = np.array(QUANTILE_LEVELS)  # an array: numpy.quantile takes half the time


class ExperimentStatus(enum.StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    CANCELLED = "cancelled"
    FAILED = "failed"

    @property
    def is_final(self) -> bool:
        return self in FINAL_STATUSES


class GenerationStatus(enum.StrEnum):
    PENDING = "pending"
    EVALUATING = "evaluating"
    COMPLETE = "complete"


class TaskState(enum.StrEnum):
    PENDING = "pending"
    DISPATCHED = "dispatched"
    DONE = "done"


FINAL_STATUSES = frozenset(
    {ExperimentStatus.COMPLETED, ExperimentStatus.CANCELLED, ExperimentStatus.FAILED}
)
#: Statuses the coordinator works on (see ``Storage.experiments_needing_work``).
ACTIVE_STATUSES = frozenset({ExperimentStatus.QUEUED, ExperimentStatus.RUNNING})

_S = ExperimentStatus
ALLOWED_TRANSITIONS: Mapping[ExperimentStatus, frozenset[ExperimentStatus]] = {
    _S.QUEUED: frozenset({_S.RUNNING, _S.PAUSED, _S.CANCELLED, _S.FAILED}),
    _S.RUNNING: frozenset({_S.PAUSED, _S.COMPLETED, _S.CANCELLED, _S.FAILED}),
    _S.PAUSED: frozenset({_S.RUNNING, _S.CANCELLED, _S.FAILED}),
    _S.COMPLETED: frozenset(),
    _S.CANCELLED: frozenset(),
    _S.FAILED: frozenset(),
}


def check_transition(experiment_id: str, current: ExperimentStatus, new: ExperimentStatus) -> None:
    """Raise :class:`InvalidTransition` unless ``current -> new`` is allowed (same -> same is)."""
    if new == current or new in ALLOWED_TRANSITIONS[current]:
        return
    if current.is_final:
        hint = f"{current} is final; create a new experiment to run it again"
    else:
        allowed = ", ".join(sorted(ALLOWED_TRANSITIONS[current]))
        hint = f"from {current} it can only go to {allowed}"
    raise InvalidTransition(experiment_id, current.value, new.value, hint)


@dataclass(frozen=True, slots=True)
class ExperimentRecord:
    """One experiment.

    ``current_generation`` counts completed generations, so it is also the index of the next
    generation to start. ``best_*`` point at the best individual so far (None before one).
    """

    id: str
    name: str
    spec: dict[str, JSONValue]
    seed: int
    status: ExperimentStatus
    created_at: datetime
    updated_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    current_generation: int
    best_fitness: float | None
    best_generation: int | None
    best_individual: int | None
    error: str | None
    owner: str | None
    ga_state: dict[str, JSONValue] | None
    lease_owner: str | None
    lease_expires_at: datetime | None


@dataclass(frozen=True, slots=True)
class ExperimentPage:
    """A page of ``list_experiments``; ``total`` counts all matches, not just ``items``."""

    items: tuple[ExperimentRecord, ...]
    total: int
    limit: int
    offset: int


@dataclass(frozen=True, slots=True)
class GenerationRecord:
    """One generation; the statistics stay None until it is complete.

    ``size`` is the number of individuals, ``evaluations`` how many have a fitness so far.
    """

    experiment_id: str
    generation: int
    seed: int
    status: GenerationStatus
    size: int
    evaluations: int
    best: float | None
    mean: float | None
    min: float | None
    std: float | None
    started_at: datetime
    finished_at: datetime | None
    wall_s: float | None
    #: The fitness at ``QUANTILE_LEVELS``, once complete (None for one completed without).
    quantiles: tuple[float, ...] | None = None


@dataclass(frozen=True, slots=True)
class GenerationTime:
    """The time an experiment's generations took: ``complete_s`` sums its complete
    generations' ``wall_s`` (measured by the coordinator while it drives them, so the time a
    paused experiment waits is not in it); ``open_started_at`` is when its open generation
    (not complete yet) started, None without one."""

    complete_s: float
    open_started_at: datetime | None


@dataclass(frozen=True, slots=True)
class IndividualRecord:
    """One chromosome of a generation and, once evaluated, its fitness."""

    experiment_id: str
    generation: int
    index: int
    chromosome: FloatArray = field(compare=False)
    fitness: float | None
    copy_fitness: FloatArray | None = field(compare=False)
    termination: JSONValue
    behaviour_share: JSONValue
    evaluated_at: datetime | None
    worker: str | None

    @property
    def evaluated(self) -> bool:
        return self.fitness is not None


@dataclass(frozen=True, slots=True)
class EvaluationRecord:
    """A worker's result for one individual, as handed to ``record_results``.

    ``copy_fitness`` holds the fitness of each evaluated copy; ``termination`` says per copy why
    and at which step it ended; both are optional.
    """

    index: int
    fitness: float
    copy_fitness: FloatArray | None = field(default=None, compare=False)
    termination: JSONValue = None
    behaviour_share: JSONValue = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.fitness):
            raise InvalidArgument(
                f"fitness={self.fitness!r} of individual {self.index} is not finite; "
                "reject the result (record_rejected) instead of storing it"
            )


@dataclass(frozen=True, slots=True, order=True)
class TaskKey:
    experiment_id: str
    generation: int
    batch: int


@dataclass(frozen=True, slots=True, order=True)
class Dispatch:
    """Job ``job_id`` was sent for the task ``key`` and is due by ``deadline`` (see
    ``Storage.mark_jobs_dispatched``)."""

    key: TaskKey
    job_id: str
    deadline: datetime


@dataclass(frozen=True, slots=True)
class NextGeneration:
    """The generation that `Storage.complete_and_start_generation` starts: its seed and
    chromosomes, split into tasks of ``batch_size`` individuals, and, for each task in batch
    order, the job (its first attempt) already sent for it. ``dispatches[i].key`` must be
    task ``i`` of the new generation."""

    seed: int
    chromosomes: npt.ArrayLike
    batch_size: int
    dispatches: tuple[Dispatch, ...]


def batch_bounds(n_individuals: int, batch_size: int) -> list[tuple[int, int]]:
    """``(first_index, stop_index)`` of each task: consecutive batches of ``batch_size``
    individuals, the last one possibly smaller."""
    return [
        (first, min(first + batch_size, n_individuals))
        for first in range(0, n_individuals, batch_size)
    ]


@dataclass(frozen=True, slots=True)
class TaskRecord:
    """One batch of a generation: individuals ``first_index <= i < stop_index``."""

    experiment_id: str
    generation: int
    batch: int
    first_index: int
    stop_index: int
    state: TaskState
    attempts: int
    deadline: datetime | None
    worker: str | None
    job_id: str | None

    @property
    def key(self) -> TaskKey:
        return TaskKey(self.experiment_id, self.generation, self.batch)


@dataclass(frozen=True, slots=True)
class GenerationStats:
    """Statistics of a finished generation; ``wall_s`` defaults to finished - started.

    ``quantiles`` are the fitness at ``QUANTILE_LEVELS`` (None: not stored).
    """

    best: float
    mean: float
    min: float
    std: float
    wall_s: float | None = None
    quantiles: tuple[float, ...] | None = None

    @classmethod
    def from_fitness(cls, fitness: npt.ArrayLike, wall_s: float | None = None) -> GenerationStats:
        values = np.asarray(fitness, dtype=np.float64)
        return cls(
            best=float(values.max()),
            mean=float(values.mean()),
            min=float(values.min()),
            std=float(values.std()),
            wall_s=wall_s,
            quantiles=tuple(np.quantile(values, _LEVELS).tolist()),
        )


@dataclass(frozen=True, slots=True)
class BestSoFar:
    """Where the experiment's best individual so far lives."""

    fitness: float
    generation: int
    index: int


#: How a rejection's reason starts when re-evaluating the result disproved it, and when the
#: result came from a worker already quarantined for the experiment (``count_rejected_total``).
VERIFICATION_FAILED = "verification failed"
QUARANTINED_WORKER = "quarantined worker"

#: The kinds a refused result is counted under (``RejectedResult.kind``, ``/metrics``' reason
#: label): disproved by re-evaluation, from a quarantined worker, or malformed.
REJECTION_KINDS = ("verification", "quarantined", "invalid")


def rejection_kind(reason: str) -> str:
    """The kind a refusal is counted under, from how its reason starts."""
    if reason.startswith(VERIFICATION_FAILED):
        return "verification"
    if reason.startswith(QUARANTINED_WORKER):
        return "quarantined"
    return "invalid"


@dataclass(frozen=True, slots=True)
class QuarantinedWorker:
    """A worker whose result for the experiment did not survive re-evaluation: the
    coordinator refuses its results for that experiment from then on. ``generation`` and
    ``batch`` name the disproved result."""

    experiment_id: str
    worker: str
    generation: int
    batch: int
    reason: str
    created_at: datetime


@dataclass(frozen=True, slots=True)
class RejectedResult:
    """A worker result the coordinator refused; ``attempt`` is the task's dispatch count,
    ``kind`` one of ``REJECTION_KINDS`` (``rejection_kind(reason)``)."""

    experiment_id: str
    generation: int
    batch: int
    attempt: int
    reason: str
    worker: str | None
    created_at: datetime
    kind: str = "invalid"


@dataclass(frozen=True, slots=True)
class RejectionTally:
    """How many of one worker's results for an experiment were refused, by kind.

    ``worker`` is the name the refused results claimed (None: a result too malformed to
    name one)."""

    worker: str | None
    by_kind: tuple[tuple[str, int], ...]

    @property
    def total(self) -> int:
        return sum(count for _, count in self.by_kind)
