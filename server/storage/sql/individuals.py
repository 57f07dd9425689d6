"""Individuals: their chromosomes, and the results stored for them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import Connection, Table, bindparam, exists, select, update

from server.storage import codec
from server.storage.errors import InvalidArgument, NotFound
from server.storage.models import NAME_LENGTH, Base, IndividualRow
from server.storage.records import (
    EvaluationRecord,
    FloatArray,
    IndividualRecord,
    TaskState,
)
from server.storage.retry import retrying
from server.storage.sql._base import (
    SqlBase,
    check_index,
    experiment_row,
    generation_row,
)
from server.storage.sql.driver import ManyRows

_INDIVIDUALS: Table = Base.metadata.tables["individuals"]
_TASKS: Table = Base.metadata.tables["evaluation_tasks"]
_GENERATIONS: Table = Base.metadata.tables["generations"]

OF_GENERATION = (
    _GENERATIONS.c.experiment_id == bindparam("b_experiment_id"),
    _GENERATIONS.c.generation == bindparam("b_generation"),
)
_LOCK_GENERATION = select(_GENERATIONS.c.evaluations).where(*OF_GENERATION).with_for_update()
# A new generation's individuals, one row each, through the DB-API's executemany (`driver`).
INSERT_INDIVIDUALS = ManyRows(
    _INDIVIDUALS.insert().values(
        experiment_id=bindparam("b_experiment_id"),
        generation=bindparam("b_generation"),
        index=bindparam("b_index"),
        chromosome=bindparam("b_chromosome"),
    ),
    row_names=("b_index", "b_chromosome"),
    constant_names=("b_experiment_id", "b_generation"),
)
# A result's values, one row per individual, through the DB-API's executemany (`driver`).
STORE_FITNESS = ManyRows(
    _INDIVIDUALS.update()
    .where(
        _INDIVIDUALS.c.experiment_id == bindparam("b_experiment_id"),
        _INDIVIDUALS.c.generation == bindparam("b_generation"),
        _INDIVIDUALS.c["index"] == bindparam("b_index"),
        _INDIVIDUALS.c.fitness.is_(None),
    )
    .values(
        fitness=bindparam("b_fitness"),
        copy_fitness=bindparam("b_copy_fitness"),
        termination=bindparam("b_termination"),
        behaviour_share=bindparam("b_behaviour_share"),
        evaluated_at=bindparam("b_evaluated_at"),
        worker=bindparam("b_worker"),
    ),
    row_names=("b_index", "b_fitness", "b_copy_fitness", "b_termination", "b_behaviour_share"),
    constant_names=("b_experiment_id", "b_generation", "b_evaluated_at", "b_worker"),
)
_COUNT_EVALUATIONS = (
    update(_GENERATIONS)
    .where(*OF_GENERATION)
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


class IndividualsMixin(SqlBase):
    """Individuals: chromosomes and fitness read back, results stored."""

    @retrying
    def get_chromosomes(self, experiment_id: str, generation: int) -> FloatArray:
        rows = self._column_in_index_order(_INDIVIDUALS.c.chromosome, experiment_id, generation)
        return codec.rows_to_chromosomes(rows)

    @retrying
    def get_fitness(self, experiment_id: str, generation: int) -> FloatArray:
        values = self._column_in_index_order(_INDIVIDUALS.c.fitness, experiment_id, generation)
        return codec.fitness_array(values)

    def _column_in_index_order(
        self, column: Any, experiment_id: str, generation: int
    ) -> Sequence[Any]:
        """One column of the generation's individuals, by index; NotFound if it is missing."""
        query = (
            select(column)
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
        return values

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
        params = result_params(results, worker)
        return self._record_results(experiment_id, generation, params, worker)

    @retrying
    def _record_results(
        self,
        experiment_id: str,
        generation: int,
        params: list[tuple[Any, ...]],
        worker: str | None,
    ) -> int:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._write_connection() as connection:
            if connection.execute(_LOCK_GENERATION, key).first() is None:
                raise NotFound("generation", f"{experiment_id}/{generation}")
            return self._store_results(connection, key, params, worker)

    def _store_results(
        self,
        connection: Connection,
        key: dict[str, Any],
        params: list[tuple[Any, ...]],
        worker: str | None,
        *,
        count: bool = True,
    ) -> int:
        """Store the results not stored yet, count them in their generation (unless
        ``count`` is False: its completion, in the same transaction, counts them), mark the
        tasks they finish done; how many were stored. Inside a write transaction."""
        if not params:
            return 0
        constants = {**key, "b_evaluated_at": self._now(), "b_worker": worker}
        stored = STORE_FITNESS.execute(connection, params, constants)
        if stored:
            if count:
                connection.execute(_COUNT_EVALUATIONS, {**key, "b_stored": stored})
            # Only tasks overlapping the stored indices can have become done now.
            indices = [p[0] for p in params]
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


def result_params(results: Sequence[EvaluationRecord], worker: str | None) -> list[tuple[Any, ...]]:
    """The results checked and encoded outside the transaction, one per index (the first
    result for an index wins), as the rows of ``STORE_FITNESS``."""
    if worker is not None:
        codec.check_text(worker, "worker", NAME_LENGTH)
    params: dict[int, tuple[Any, ...]] = {}
    for result in results:
        if result.index not in params:
            params[result.index] = (
                result.index,
                codec.check_finite(result.fitness, "fitness"),
                codec.floats_to_bytes(result.copy_fitness),
                codec.to_json_or_none(result.termination, "termination"),
                codec.to_json_or_none(result.behaviour_share, "behaviour_share"),
            )
    return list(params.values())
