"""Generations and their individuals (chromosomes and results)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy.typing as npt
from sqlalchemy import Table, bindparam, exists, func, select, update

from server.storage import codec
from server.storage.errors import Conflict, IncompleteGeneration, InvalidArgument, NotFound
from server.storage.models import (
    NAME_LENGTH,
    Base,
    GenerationRow,
    IndividualRow,
)
from server.storage.records import (
    BestSoFar,
    EvaluationRecord,
    ExperimentStatus,
    FloatArray,
    GenerationRecord,
    GenerationStats,
    GenerationStatus,
    IndividualRecord,
    JSONValue,
    TaskState,
)
from server.storage.retry import retrying
from server.storage.sql._base import (
    SqlBase,
    check_index,
    experiment_row,
    generation_row,
)

_INDIVIDUALS: Table = Base.metadata.tables["individuals"]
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
_COUNT_UNEVALUATED = select(func.count()).where(
    _INDIVIDUALS.c.experiment_id == bindparam("b_experiment_id"),
    _INDIVIDUALS.c.generation == bindparam("b_generation"),
    _INDIVIDUALS.c.fitness.is_(None),
)

_OF_GENERATION = (
    _GENERATIONS.c.experiment_id == bindparam("b_experiment_id"),
    _GENERATIONS.c.generation == bindparam("b_generation"),
)
_SELECT_GENERATION = select(_GENERATIONS).where(*_OF_GENERATION)
_LOCK_GENERATION = select(_GENERATIONS.c.evaluations).where(*_OF_GENERATION).with_for_update()
_STORE_FITNESS = (
    _INDIVIDUALS.update()
    .where(
        _INDIVIDUALS.c.experiment_id == bindparam("b_experiment_id"),
        _INDIVIDUALS.c.generation == bindparam("b_generation"),
        _INDIVIDUALS.c["index"] == bindparam("b_index"),
        _INDIVIDUALS.c.fitness.is_(None),
    )
    .values(evaluated_at=bindparam("b_evaluated_at"), worker=bindparam("b_worker"))
)
_COUNT_EVALUATIONS = (
    update(_GENERATIONS)
    .where(*_OF_GENERATION)
    .values(evaluations=_GENERATIONS.c.evaluations + bindparam("b_stored"))
)
_UNEVALUATED_IN_TASK = exists().where(
    _INDIVIDUALS.c.experiment_id == _TASKS.c.experiment_id,
    _INDIVIDUALS.c.generation == _TASKS.c.generation,
    _INDIVIDUALS.c["index"] >= _TASKS.c.first_index,
    _INDIVIDUALS.c["index"] < _TASKS.c.stop_index,
    _INDIVIDUALS.c.fitness.is_(None),
)
_TASKS_DONE_NO_WORKER = (
    update(_TASKS)
    .where(
        _TASKS.c.experiment_id == bindparam("b_experiment_id"),
        _TASKS.c.generation == bindparam("b_generation"),
        _TASKS.c.state != TaskState.DONE.value,
        _TASKS.c.first_index <= bindparam("b_last"),
        _TASKS.c.stop_index > bindparam("b_first"),
        ~_UNEVALUATED_IN_TASK,
    )
    .values(state=TaskState.DONE.value)
)
_TASKS_DONE = _TASKS_DONE_NO_WORKER.values(worker=bindparam("b_worker"))


class GenerationsMixin(SqlBase):
    """Generations and their individuals: start, results, completion."""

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
        if batch_size < 1:
            raise InvalidArgument(f"batch_size={batch_size} must be at least 1")
        rows = codec.chromosomes_to_rows(chromosomes)  # validate and encode outside the lock
        bounds = [
            (first, min(first + batch_size, len(rows))) for first in range(0, len(rows), batch_size)
        ]
        return self._start_generation(
            experiment_id, generation, codec.check_seed(seed), rows, bounds
        )

    @retrying
    def _start_generation(
        self,
        experiment_id: str,
        generation: int,
        seed: int,
        rows: list[bytes],
        bounds: list[tuple[int, int]],
    ) -> GenerationRecord:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._write() as session:
            connection = session.connection()
            experiment = connection.execute(_LOCK_EXPERIMENT, key).first()
            if experiment is None:
                raise NotFound("experiment", experiment_id)
            existing = connection.execute(_SELECT_GENERATION, key).first()
            if existing is not None:
                return codec.generation_record(existing._mapping)
            if ExperimentStatus(experiment.status).is_final:
                raise Conflict(
                    f"experiment {experiment_id!r} is {experiment.status}; "
                    "no new generation can start"
                )
            if generation != experiment.current_generation:
                raise Conflict(
                    f"cannot start generation {generation} of experiment {experiment_id!r}: "
                    f"{experiment.current_generation} generation(s) are complete, so the next "
                    f"one is {experiment.current_generation}"
                )
            record = GenerationRecord(
                experiment_id=experiment_id,
                generation=generation,
                seed=seed,
                status=GenerationStatus.PENDING,
                size=len(rows),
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
                    "seed": seed,
                    "status": record.status.value,
                    "size": record.size,
                    "evaluations": 0,
                    "started_at": record.started_at,
                },
            )
            ids = {"experiment_id": experiment_id, "generation": generation}
            connection.execute(
                _INDIVIDUALS.insert(),
                [{**ids, "index": i, "chromosome": data} for i, data in enumerate(rows)],
            )
            connection.execute(
                _TASKS.insert(),
                [
                    {
                        **ids,
                        "batch": batch,
                        "first_index": first,
                        "stop_index": stop,
                        "state": TaskState.PENDING.value,
                        "attempts": 0,
                    }
                    for batch, (first, stop) in enumerate(bounds)
                ],
            )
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

    def complete_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state: Mapping[str, JSONValue],
        best: BestSoFar | None,
    ) -> GenerationRecord:
        for field in ("best", "mean", "min", "std"):
            codec.check_finite(getattr(stats, field), f"stats.{field}")
        if stats.wall_s is not None:
            codec.check_finite(stats.wall_s, "stats.wall_s")
        if best is not None:
            codec.check_finite(best.fitness, "best.fitness")
        if not isinstance(ga_state, Mapping):
            raise InvalidArgument(f"ga_state must be a mapping, not {type(ga_state).__name__}")
        state_json = codec.to_json(dict(ga_state), "ga_state")
        return self._complete_generation(experiment_id, generation, stats, state_json, best)

    @retrying
    def _complete_generation(
        self,
        experiment_id: str,
        generation: int,
        stats: GenerationStats,
        ga_state_json: str,
        best: BestSoFar | None,
    ) -> GenerationRecord:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._write() as session:
            connection = session.connection()
            experiment = connection.execute(_LOCK_EXPERIMENT, key).first()
            if experiment is None:
                raise NotFound("experiment", experiment_id)
            row = connection.execute(_SELECT_GENERATION.with_for_update(), key).first()
            if row is None:
                raise NotFound("generation", f"{experiment_id}/{generation}")
            stored = codec.generation_record(row._mapping)
            if stored.status == GenerationStatus.COMPLETE:
                return stored
            missing = connection.execute(_COUNT_UNEVALUATED, key).scalar_one()
            if missing:
                raise IncompleteGeneration(experiment_id, generation, missing)
            now = self._now()
            wall_s = (
                stats.wall_s
                if stats.wall_s is not None
                else (now - stored.started_at).total_seconds()
            )
            done = {
                "status": GenerationStatus.COMPLETE.value,
                "best": stats.best,
                "mean": stats.mean,
                "min": stats.min,
                "std": stats.std,
                "finished_at": now,
                "wall_s": wall_s,
            }
            connection.execute(update(_GENERATIONS).where(*_OF_GENERATION).values(**done), key)
            advanced = {
                "ga_state": ga_state_json,
                "current_generation": max(experiment.current_generation, generation + 1),
                "updated_at": now,
            }
            if best is not None:
                advanced |= {
                    "best_fitness": best.fitness,
                    "best_generation": best.generation,
                    "best_individual": best.index,
                }
            connection.execute(
                update(_EXPERIMENTS).where(_EXPERIMENTS.c.id == experiment_id).values(**advanced)
            )
            return dataclasses.replace(
                stored,
                status=GenerationStatus.COMPLETE,
                best=stats.best,
                mean=stats.mean,
                min=stats.min,
                std=stats.std,
                finished_at=now,
                wall_s=wall_s,
            )

    # -- individuals ---------------------------------------------------------------------------

    @retrying
    def get_chromosomes(self, experiment_id: str, generation: int) -> FloatArray:
        query = (
            select(_INDIVIDUALS.c.chromosome)
            .where(
                _INDIVIDUALS.c.experiment_id == experiment_id,
                _INDIVIDUALS.c.generation == generation,
            )
            .order_by(_INDIVIDUALS.c["index"])
        )
        with self._read() as session:
            rows = session.connection().execute(query).scalars().all()
            if not rows:
                generation_row(session, experiment_id, generation)  # NotFound if missing
        return codec.rows_to_chromosomes(rows)

    @retrying
    def get_fitness(self, experiment_id: str, generation: int) -> FloatArray:
        query = (
            select(_INDIVIDUALS.c.fitness)
            .where(
                _INDIVIDUALS.c.experiment_id == experiment_id,
                _INDIVIDUALS.c.generation == generation,
            )
            .order_by(_INDIVIDUALS.c["index"])
        )
        with self._read() as session:
            values = session.connection().execute(query).scalars().all()
            if not values:
                generation_row(session, experiment_id, generation)  # NotFound if missing
        return codec.fitness_array(values)

    @retrying
    def get_individuals(
        self,
        experiment_id: str,
        generation: int,
        *,
        only_unevaluated: bool = False,
        limit: int | None = None,
        offset: int = 0,
    ) -> tuple[IndividualRecord, ...]:
        if limit is not None and limit < 0:
            raise InvalidArgument(f"limit={limit} must be >= 0 (or None for all)")
        check_index(offset, "offset")
        query = select(IndividualRow).where(
            IndividualRow.experiment_id == experiment_id, IndividualRow.generation == generation
        )
        if only_unevaluated:
            query = query.where(IndividualRow.fitness.is_(None))
        query = query.order_by(IndividualRow.index).offset(offset).limit(limit)
        with self._read() as session:
            return tuple(codec.individual_record(row) for row in session.scalars(query))

    def record_results(
        self,
        experiment_id: str,
        generation: int,
        results: Sequence[EvaluationRecord],
        worker: str | None,
    ) -> int:
        if worker is not None:
            codec.check_text(worker, "worker", NAME_LENGTH)
        params: dict[int, dict[str, Any]] = {}
        for result in results:  # the first result for an index in this call wins too
            params.setdefault(
                result.index,
                {
                    "b_index": result.index,
                    "fitness": codec.check_finite(result.fitness, "fitness"),
                    "copy_fitness": codec.floats_to_bytes(result.copy_fitness),
                    "termination": codec.to_json_or_none(result.termination, "termination"),
                    "behaviour_share": codec.to_json_or_none(
                        result.behaviour_share, "behaviour_share"
                    ),
                },
            )
        return self._record_results(experiment_id, generation, list(params.values()), worker)

    @retrying
    def _record_results(
        self,
        experiment_id: str,
        generation: int,
        params: list[dict[str, Any]],
        worker: str | None,
    ) -> int:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._write() as session:
            connection = session.connection()
            if connection.execute(_LOCK_GENERATION, key).first() is None:
                raise NotFound("generation", f"{experiment_id}/{generation}")
            if not params:
                return 0
            now = self._now()
            rows = [{**key, **p, "b_evaluated_at": now, "b_worker": worker} for p in params]
            stored = int(connection.execute(_STORE_FITNESS, rows).rowcount)
            if stored:
                connection.execute(_COUNT_EVALUATIONS, {**key, "b_stored": stored})
                # Only tasks overlapping the stored indices can have become done now.
                indices = [p["b_index"] for p in params]
                done = {"b_first": min(indices), "b_last": max(indices)}
                statement = _TASKS_DONE if worker else _TASKS_DONE_NO_WORKER
                connection.execute(statement, {**key, **done, "b_worker": worker})
            return stored

    @retrying
    def best_individual(self, experiment_id: str) -> IndividualRecord | None:
        with self._read() as session:
            experiment = experiment_row(session, experiment_id)
            if experiment.best_generation is None or experiment.best_individual is None:
                return None
            row = session.get(
                IndividualRow,
                (experiment_id, experiment.best_generation, experiment.best_individual),
            )
            return None if row is None else codec.individual_record(row)
