"""Generations and their individuals (chromosomes and results)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy.typing as npt
from sqlalchemy import Table, bindparam, exists, select, update

from server.storage import codec
from server.storage.errors import Conflict, IncompleteGeneration, InvalidArgument
from server.storage.models import (
    NAME_LENGTH,
    Base,
    GenerationRow,
    IndividualRow,
    TaskRow,
)
from server.storage.records import (
    BestSoFar,
    EvaluationRecord,
    ExperimentStatus,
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
    count_unevaluated,
    experiment_row,
    generation_row,
    rows_changed,
)

_INDIVIDUALS: Table = Base.metadata.tables["individuals"]
_TASKS: Table = Base.metadata.tables["evaluation_tasks"]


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
        return self._start_generation(
            experiment_id, generation, codec.check_seed(seed), rows, batch_size
        )

    @retrying
    def _start_generation(
        self, experiment_id: str, generation: int, seed: int, rows: list[bytes], batch_size: int
    ) -> GenerationRecord:
        with self._write() as session:
            experiment = experiment_row(session, experiment_id, lock=True)
            existing = session.get(GenerationRow, (experiment_id, generation))
            if existing is not None:
                return codec.generation_record(existing)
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
            row = GenerationRow(
                experiment_id=experiment_id,
                generation=generation,
                seed=seed,
                status=GenerationStatus.PENDING.value,
                size=len(rows),
                evaluations=0,
                started_at=self._now(),
            )
            session.add(row)
            session.flush()
            key = {"experiment_id": experiment_id, "generation": generation}
            session.execute(
                _INDIVIDUALS.insert(),
                [{**key, "index": i, "chromosome": data} for i, data in enumerate(rows)],
            )
            session.execute(
                _TASKS.insert(),
                [
                    {
                        **key,
                        "batch": batch,
                        "first_index": first,
                        "stop_index": min(first + batch_size, len(rows)),
                        "state": TaskState.PENDING.value,
                        "attempts": 0,
                    }
                    for batch, first in enumerate(range(0, len(rows), batch_size))
                ],
            )
            return codec.generation_record(row)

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
        with self._write() as session:
            experiment = experiment_row(session, experiment_id, lock=True)
            row = generation_row(session, experiment_id, generation, lock=True)
            if row.status == GenerationStatus.COMPLETE.value:
                return codec.generation_record(row)
            missing = count_unevaluated(session, experiment_id, generation)
            if missing:
                raise IncompleteGeneration(experiment_id, generation, missing)
            now = self._now()
            row.status = GenerationStatus.COMPLETE.value
            row.best, row.mean, row.min, row.std = stats.best, stats.mean, stats.min, stats.std
            row.finished_at = now
            row.wall_s = (
                stats.wall_s if stats.wall_s is not None else (now - row.started_at).total_seconds()
            )
            experiment.ga_state = ga_state_json
            experiment.current_generation = max(experiment.current_generation, generation + 1)
            experiment.updated_at = now
            if best is not None:
                experiment.best_fitness = best.fitness
                experiment.best_generation = best.generation
                experiment.best_individual = best.index
            session.flush()
            return codec.generation_record(row)

    # -- individuals ---------------------------------------------------------------------------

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
        with self._write() as session:
            row = generation_row(session, experiment_id, generation, lock=True)
            stored = 0
            if params:
                now = self._now()
                stored = (
                    session.connection()
                    .execute(
                        _INDIVIDUALS.update()
                        .where(
                            _INDIVIDUALS.c.experiment_id == experiment_id,
                            _INDIVIDUALS.c.generation == generation,
                            _INDIVIDUALS.c["index"] == bindparam("b_index"),
                            _INDIVIDUALS.c.fitness.is_(None),
                        )
                        .values(evaluated_at=now, worker=worker),
                        params,
                    )
                    .rowcount
                )
            if stored:
                row.evaluations += stored
                session.flush()
            unevaluated = exists().where(
                IndividualRow.experiment_id == TaskRow.experiment_id,
                IndividualRow.generation == TaskRow.generation,
                IndividualRow.index >= TaskRow.first_index,
                IndividualRow.index < TaskRow.stop_index,
                IndividualRow.fitness.is_(None),
            )
            done = {"state": TaskState.DONE.value} | ({"worker": worker} if worker else {})
            rows_changed(
                session,
                update(TaskRow)
                .where(
                    TaskRow.experiment_id == experiment_id,
                    TaskRow.generation == generation,
                    TaskRow.state != TaskState.DONE.value,
                    ~unevaluated,
                )
                .values(**done),
            )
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
