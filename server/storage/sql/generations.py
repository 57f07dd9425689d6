"""Generations: their start and completion (their individuals' results: `individuals`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, Table, bindparam, func, select, update

from server.storage import codec
from server.storage.errors import (
    Conflict,
    IncompleteGeneration,
    InvalidArgument,
    NotFound,
)
from server.storage.models import (
    NAME_LENGTH,
    QUANTILE_COLUMNS,
    Base,
    GenerationRow,
)
from server.storage.records import (
    QUANTILE_LEVELS,
    BestSoFar,
    Dispatch,
    EvaluationRecord,
    ExperimentStatus,
    FloatArray,
    GenerationRecord,
    GenerationStats,
    GenerationStatus,
    GenerationTime,
    JSONValue,
    NextGeneration,
    TaskKey,
    TaskState,
    batch_bounds,
)
from server.storage.result_codec import StoredResult
from server.storage.retry import retrying
from server.storage.sql._base import (
    check_index,
    experiment_row,
    generation_row,
)
from server.storage.sql.individuals import (
    OF_GENERATION,
    STORE_EVALUATED,
    IndividualsMixin,
    evaluated_mask,
    no_results,
    result_params,
)
from server.storage.sql.populations import (
    EncodedPopulation,
    encode_population,
    read_population,
    stored_checksum,
)

_POPULATIONS: Table = Base.metadata.tables["populations"]
_TASKS: Table = Base.metadata.tables["evaluation_tasks"]
_GENERATIONS: Table = Base.metadata.tables["generations"]
_EXPERIMENTS: Table = Base.metadata.tables["experiments"]

# The hot paths of a run use Core statements built once (SQLAlchemy caches their compiled
# form), not ORM objects: a generation's start, results and completion cost a third as much.
_LOCK_EXPERIMENT = (
    select(_EXPERIMENTS.c.status, _EXPERIMENTS.c.current_generation)
    .where(_EXPERIMENTS.c.id == bindparam("b_experiment_id"))
    .with_for_update()
)
_SELECT_GENERATION = select(_GENERATIONS).where(*OF_GENERATION)
# The generation to complete, locked: its `evaluated` bits are then the latest.
_LOCK_GENERATION_TO_COMPLETE = select(_GENERATIONS).where(*OF_GENERATION).with_for_update()
# Once every individual has a result, the count of stored results is the size.
_COMPLETE_GENERATION = (
    update(_GENERATIONS)
    .where(*OF_GENERATION)
    .values(
        status=GenerationStatus.COMPLETE.value,
        evaluations=_GENERATIONS.c.size,
        finished_at=bindparam("b_finished_at"),
        wall_s=bindparam("b_wall_s"),
        **{name: bindparam(f"b_{name}") for name in ("best", "mean", "min", "std")},
        **{name: bindparam(f"b_{name}") for name in QUANTILE_COLUMNS},
    )
)
_COMPLETE_GENERATION_WITH_BITS = _COMPLETE_GENERATION.values(evaluated=bindparam("b_evaluated"))
_ADVANCE_EXPERIMENT = (
    update(_EXPERIMENTS)
    .where(_EXPERIMENTS.c.id == bindparam("b_experiment_id"))
    .values(
        ga_state=bindparam("b_ga_state"),
        current_generation=bindparam("b_current_generation"),
        updated_at=bindparam("b_updated_at"),
    )
)
_ADVANCE_EXPERIMENT_TO_BEST = _ADVANCE_EXPERIMENT.values(
    best_fitness=bindparam("b_best_fitness"),
    best_generation=bindparam("b_best_generation"),
    best_individual=bindparam("b_best_individual"),
)


class _ChangedReference(Conflict):
    """The generation a new one was coded against is no longer stored as it was (another
    process replaced it): code the new one again against storage's."""


class GenerationsMixin(IndividualsMixin):
    """Generations: start, completion, and completion with the next one's start."""

    # -- generations ---------------------------------------------------------------------------

    def start_generation(
        self,
        experiment_id: str,
        generation: int,
        seed: int,
        chromosomes: npt.ArrayLike,
        batch_size: int,
    ) -> GenerationRecord:
        check_index(generation, "generation")
        start = _checked_start(seed, chromosomes, batch_size)
        try:
            coded = self._encoded_start(experiment_id, generation, start)
            return self._start_generation(experiment_id, generation, coded)
        except _ChangedReference:
            coded = self._encoded_start(experiment_id, generation, start, read=True)
            return self._start_generation(experiment_id, generation, coded)

    @retrying
    def _encoded_start(
        self, experiment_id: str, generation: int, start: _Start, *, read: bool = False
    ) -> _Start:
        """``start`` with its chromosomes coded, outside the transaction that stores them,
        against the stored chromosomes of the generation before: as this instance stored
        them last, without a read (unless ``read``), else read through the cache."""
        reference = None
        if generation > 0:
            if not read:
                reference = self._populations.latest(experiment_id, generation - 1)
            if reference is None:
                with self._read() as session:
                    reference = read_population(
                        session.connection(), self._populations, experiment_id, generation - 1
                    )
        encoded = encode_population(start.chromosomes, generation, reference)
        return dataclasses.replace(start, population=encoded)

    @contextmanager
    def _locked_experiment(self, key: dict[str, Any]) -> Iterator[tuple[Connection, Any]]:
        """A write transaction holding the lock on the experiment of ``key``, and its status
        and completed-generation count; NotFound if there is no such experiment."""
        with self._write_connection() as connection:
            experiment = connection.execute(_LOCK_EXPERIMENT, key).first()
            if experiment is None:
                raise NotFound("experiment", key["b_experiment_id"])
            yield connection, experiment

    @retrying
    def _start_generation(
        self, experiment_id: str, generation: int, start: _Start
    ) -> GenerationRecord:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._locked_experiment(key) as (connection, experiment):
            existing = connection.execute(_SELECT_GENERATION, key).first()
            if existing is not None:
                return codec.generation_record(existing._mapping)
            record = self._insert_generation(
                connection, experiment.status, experiment.current_generation, key, start
            )
        self._cache_population(experiment_id, generation, start)
        return record

    def _cache_population(self, experiment_id: str, generation: int, start: _Start) -> None:
        """Keep a committed generation's chromosomes: the next one is coded against them."""
        assert start.population is not None
        self._populations.stored(
            experiment_id, generation, start.population.checksum, start.population.chromosomes
        )

    def _insert_generation(
        self,
        connection: Connection,
        experiment_status: str,
        current_generation: int,
        key: dict[str, Any],
        start: _Start,
    ) -> GenerationRecord:
        """Insert a generation that does not exist yet, its individuals and its tasks (already
        dispatched if ``start.dispatches``), under the experiment's lock."""
        experiment_id, generation = key["b_experiment_id"], key["b_generation"]
        if ExperimentStatus(experiment_status).is_final:
            raise Conflict(
                f"experiment {experiment_id!r} is {experiment_status}; no new generation can start"
            )
        if generation != current_generation:
            raise Conflict(
                f"cannot start generation {generation} of experiment {experiment_id!r}: "
                f"{current_generation} generation(s) are complete, so the next "
                f"one is {current_generation}"
            )
        status = GenerationStatus.EVALUATING if start.dispatches else GenerationStatus.PENDING
        record = GenerationRecord(
            experiment_id=experiment_id,
            generation=generation,
            seed=start.seed,
            status=status,
            size=len(start.chromosomes),
            evaluations=0,
            best=None,
            mean=None,
            min=None,
            std=None,
            started_at=self._now(),
            finished_at=None,
            wall_s=None,
        )
        connection.execute(
            _GENERATIONS.insert(),
            {
                "experiment_id": experiment_id,
                "generation": generation,
                "seed": start.seed,
                "status": status.value,
                "size": record.size,
                "evaluations": 0,
                "started_at": record.started_at,
                "evaluated": no_results(record.size),
            },
        )
        population = start.population
        assert population is not None
        if population.reference is not None and population.reference_checksum != stored_checksum(
            connection, experiment_id, population.reference
        ):
            self._populations.forget_latest(experiment_id)
            raise _ChangedReference(
                f"the chromosomes of generation {population.reference} of experiment "
                f"{experiment_id!r} changed while generation {generation} was being stored; retry"
            )
        connection.execute(_POPULATIONS.insert(), population.row(experiment_id, generation))
        ids = {"experiment_id": experiment_id, "generation": generation}
        tasks = [
            {
                **ids,
                "batch": batch,
                "first_index": first,
                "stop_index": stop,
                "state": TaskState.PENDING.value,
                "attempts": 0,
            }
            for batch, (first, stop) in enumerate(start.bounds)
        ]
        for task, dispatch in zip(tasks, start.dispatches, strict=False):
            if dispatch.key != TaskKey(experiment_id, generation, task["batch"]):
                raise InvalidArgument(
                    f"dispatch {dispatch.key} is not for task {task['batch']} of generation "
                    f"{generation} of experiment {experiment_id!r}; give one per task, in order"
                )
            task |= {
                "state": TaskState.DISPATCHED.value,
                "attempts": 1,
                "job_id": dispatch.job_id,
                "deadline": dispatch.deadline,
            }
        connection.execute(_TASKS.insert(), tasks)
        return record

    @retrying
    def get_generation(self, experiment_id: str, generation: int) -> GenerationRecord:
        with self._read() as session:
            return codec.generation_record(generation_row(session, experiment_id, generation))

    @retrying
    def generation_history(self, experiment_id: str) -> tuple[GenerationRecord, ...]:
        with self._read() as session:
            experiment_row(session, experiment_id)
            rows = session.scalars(
                select(GenerationRow)
                .where(GenerationRow.experiment_id == experiment_id)
                .order_by(GenerationRow.generation)
            )
            return tuple(codec.generation_record(row) for row in rows)

    def generation_time(self, experiment_id: str) -> GenerationTime:
        of = GenerationRow.experiment_id == experiment_id
        complete = GenerationRow.status == GenerationStatus.COMPLETE.value
        with self._read() as session:
            experiment_row(session, experiment_id)
            total = session.scalar(select(func.sum(GenerationRow.wall_s)).where(of, complete))
            opened = session.scalar(select(func.max(GenerationRow.started_at)).where(of, ~complete))
        return GenerationTime(float(total or 0.0), opened)

    def complete_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
    ) -> GenerationRecord:
        completion = _checked_completion(stats, ga_state, best)
        return self._complete_generation(experiment_id, generation, completion)

    @retrying
    def _complete_generation(
        self, experiment_id: str, generation: int, completion: _Completion
    ) -> GenerationRecord:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._locked_experiment(key) as (connection, experiment):
            return self._complete(connection, experiment, key, completion)

    def complete_and_start_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
        next_generation: NextGeneration,
        *,
        last_results: Sequence[EvaluationRecord] = (),
        worker: str | None = None,
        earlier_results: Sequence[tuple[Sequence[EvaluationRecord], str | None]] = (),
    ) -> GenerationRecord | None:
        check_index(generation, "generation")
        completion = _checked_completion(stats, ga_state, best)
        start = _checked_start(
            next_generation.seed,
            next_generation.chromosomes,
            next_generation.batch_size,
            tuple(next_generation.dispatches),
        )
        batches = [(result_params(r, w), w) for r, w in (*earlier_results, (last_results, worker))]
        batches = [b for b in batches if b[0]]
        try:
            coded = self._encoded_start(experiment_id, generation + 1, start)
            return self._complete_and_start(experiment_id, generation, completion, coded, batches)
        except _ChangedReference:
            coded = self._encoded_start(experiment_id, generation + 1, start, read=True)
            return self._complete_and_start(experiment_id, generation, completion, coded, batches)

    @retrying
    def _complete_and_start(
        self,
        experiment_id: str,
        generation: int,
        completion: _Completion,
        start: _Start,
        batches: list[tuple[list[StoredResult], str | None]],
    ) -> GenerationRecord | None:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        next_key = {**key, "b_generation": generation + 1}
        with self._locked_experiment(key) as (connection, experiment):
            if batches and experiment.status != ExperimentStatus.RUNNING.value:
                raise Conflict(
                    f"experiment {experiment_id!r} is {experiment.status}, not running: "
                    "no generation of it starts now"
                )
            # The generation is read (locked) once: its results are stored against its bits,
            # which its completion's update then writes.
            row = connection.execute(_LOCK_GENERATION_TO_COMPLETE, key).first()
            if row is None:
                raise NotFound("generation", f"{experiment_id}/{generation}")
            evaluated = evaluated_mask(row.evaluated, row.size)
            stored = (
                self._store_batches(
                    connection, key, batches, count=False, locked=(row.size, evaluated)
                )
                if batches
                else []
            )
            for (params, _), count in zip(batches, stored, strict=True):
                if count != len(params):
                    raise Conflict(
                        f"a result of generation {generation} of experiment {experiment_id!r} "
                        "was stored already; store them with record_results"
                    )
            bits = np.packbits(evaluated).tobytes() if any(stored) else None
            self._complete(connection, experiment, key, completion, row=row, bits=bits)
            # A generation is only ever started as the experiment's current one (a rollback
            # deletes from its current one on): none after the current one exists.
            if (
                experiment.current_generation > generation
                and connection.execute(_SELECT_GENERATION, next_key).first() is not None
            ):
                return None
            current_generation = max(experiment.current_generation, generation + 1)
            record = self._insert_generation(
                connection, experiment.status, current_generation, next_key, start
            )
        self._cache_population(experiment_id, generation + 1, start)
        return record

    def _complete(
        self,
        connection: Connection,
        experiment: Any,
        key: dict[str, Any],
        completion: _Completion,
        *,
        row: Any = None,
        bits: bytes | None = None,
    ) -> GenerationRecord:
        """Complete the generation under the experiment's lock (nothing if it already is).

        ``row``: the generation as read, locked, in this transaction (else read here);
        ``bits``: its ``evaluated`` bits since results were stored in this transaction
        without writing them, written with the completion."""
        experiment_id, generation = key["b_experiment_id"], key["b_generation"]
        if row is None:
            row = connection.execute(_LOCK_GENERATION_TO_COMPLETE, key).first()
        if row is None:
            raise NotFound("generation", f"{experiment_id}/{generation}")
        stored = codec.generation_record(row._mapping)
        if stored.status == GenerationStatus.COMPLETE:
            if bits is not None:
                connection.execute(STORE_EVALUATED, {**key, "b_evaluated": bits})
            return stored
        evaluated = row.evaluated if bits is None else bits
        missing = stored.size - int(evaluated_mask(evaluated, stored.size).sum())
        if missing:
            raise IncompleteGeneration(experiment_id, generation, missing)
        stats, best = completion.stats, completion.best
        now = self._now()
        wall_s = (
            stats.wall_s if stats.wall_s is not None else (now - stored.started_at).total_seconds()
        )
        done = {
            "b_best": stats.best,
            "b_mean": stats.mean,
            "b_min": stats.min,
            "b_std": stats.std,
            "b_finished_at": now,
            "b_wall_s": wall_s,
            **{f"b_{k}": v for k, v in codec.quantile_columns(stats.quantiles).items()},
        }
        if bits is None:
            connection.execute(_COMPLETE_GENERATION, {**key, **done})
        else:
            connection.execute(_COMPLETE_GENERATION_WITH_BITS, {**key, **done, "b_evaluated": bits})
        advanced = {
            "b_experiment_id": experiment_id,
            "b_ga_state": completion.ga_state_json,
            "b_current_generation": max(experiment.current_generation, generation + 1),
            "b_updated_at": now,
        }
        if best is None:
            connection.execute(_ADVANCE_EXPERIMENT, advanced)
        else:
            best_columns = {
                "b_best_fitness": best.fitness,
                "b_best_generation": best.generation,
                "b_best_individual": best.index,
            }
            connection.execute(_ADVANCE_EXPERIMENT_TO_BEST, {**advanced, **best_columns})
        return dataclasses.replace(
            stored,
            status=GenerationStatus.COMPLETE,
            evaluations=stored.size,
            best=stats.best,
            mean=stats.mean,
            min=stats.min,
            std=stats.std,
            finished_at=now,
            wall_s=wall_s,
            quantiles=stats.quantiles,
        )


@dataclass(frozen=True, slots=True)
class _Start:
    """A new generation, checked and encoded outside the transaction."""

    seed: int
    chromosomes: FloatArray
    bounds: list[tuple[int, int]]
    dispatches: tuple[Dispatch, ...] = ()
    population: EncodedPopulation | None = None  # set by `_encoded_start`


def _checked_start(
    seed: int,
    chromosomes: npt.ArrayLike,
    batch_size: int,
    dispatches: tuple[Dispatch, ...] = (),
) -> _Start:
    if batch_size < 1:
        raise InvalidArgument(f"batch_size={batch_size} must be at least 1")
    checked_chromosomes = codec.checked_chromosomes(chromosomes)
    bounds = batch_bounds(len(checked_chromosomes), batch_size)
    if dispatches and len(dispatches) != len(bounds):
        raise InvalidArgument(
            f"{len(dispatches)} dispatches for {len(bounds)} tasks; give one per task, in order"
        )
    checked = tuple(
        Dispatch(
            d.key,
            codec.check_text(d.job_id, "job_id", NAME_LENGTH),
            codec.check_aware(d.deadline, "deadline"),
        )
        for d in dispatches
    )
    return _Start(codec.check_seed(seed), checked_chromosomes, bounds, checked)


@dataclass(frozen=True, slots=True)
class _Completion:
    """A generation's completion, checked and encoded outside the transaction."""

    stats: GenerationStats
    ga_state_json: str
    best: BestSoFar | None


def _checked_completion(
    stats: GenerationStats, ga_state: Mapping[str, JSONValue], best: BestSoFar | None
) -> _Completion:
    for field in ("best", "mean", "min", "std"):
        codec.check_finite(getattr(stats, field), f"stats.{field}")
    if stats.quantiles is not None:
        if len(stats.quantiles) != len(QUANTILE_LEVELS):
            raise InvalidArgument(
                f"stats.quantiles has {len(stats.quantiles)} values; give one per level of "
                f"QUANTILE_LEVELS {QUANTILE_LEVELS}, or None"
            )
        for level, value in zip(QUANTILE_LEVELS, stats.quantiles, strict=True):
            codec.check_finite(value, f"stats.quantiles[{level}]")
    if stats.wall_s is not None:
        codec.check_finite(stats.wall_s, "stats.wall_s")
    if best is not None:
        codec.check_finite(best.fitness, "best.fitness")
    if not isinstance(ga_state, Mapping):
        raise InvalidArgument(f"ga_state must be a mapping, not {type(ga_state).__name__}")
    return _Completion(stats, codec.to_json(dict(ga_state), "ga_state"), best)
