"""Individuals: their chromosomes (``populations``), and the results stored for them.

A generation's results are stored a write at a time: each write is one ``result_chunks``
row holding every result it stored (``server.storage.result_codec``), and the generation's
``evaluated`` bits say which individuals have one, so the first result for an individual
wins without a row per individual.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import Connection, Table, bindparam, select, update

from server.storage import codec, result_codec
from server.storage.errors import InvalidArgument, NotFound
from server.storage.models import NAME_LENGTH, Base
from server.storage.records import (
    EvaluationRecord,
    FloatArray,
    IndividualRecord,
    TaskState,
)
from server.storage.result_batch import ResultBatch
from server.storage.result_codec import StoredResult
from server.storage.retry import retrying
from server.storage.sql._base import SqlBase, check_index, experiment_row
from server.storage.sql.populations import PopulationCache, frozen, read_population

_CHUNKS: Table = Base.metadata.tables["result_chunks"]
_TASKS: Table = Base.metadata.tables["evaluation_tasks"]
_GENERATIONS: Table = Base.metadata.tables["generations"]

OF_GENERATION = (
    _GENERATIONS.c.experiment_id == bindparam("b_experiment_id"),
    _GENERATIONS.c.generation == bindparam("b_generation"),
)
_LOCK_GENERATION = (
    select(_GENERATIONS.c.size, _GENERATIONS.c.evaluated).where(*OF_GENERATION).with_for_update()
)
_GENERATION_SIZE = select(_GENERATIONS.c.size).where(*OF_GENERATION)
STORE_EVALUATED = (
    update(_GENERATIONS).where(*OF_GENERATION).values(evaluated=bindparam("b_evaluated"))
)
_STORE_EVALUATED_AND_COUNT = STORE_EVALUATED.values(
    evaluations=_GENERATIONS.c.evaluations + bindparam("b_stored")
)
_CHUNKS_OF_GENERATION = (
    select(_CHUNKS.c.data, _CHUNKS.c.evaluated_at, _CHUNKS.c.worker)
    .where(
        _CHUNKS.c.experiment_id == bindparam("b_experiment_id"),
        _CHUNKS.c.generation == bindparam("b_generation"),
    )
    .order_by(_CHUNKS.c.first_index)
)
_OPEN_TASKS = select(_TASKS.c.batch, _TASKS.c.first_index, _TASKS.c.stop_index).where(
    _TASKS.c.experiment_id == bindparam("b_experiment_id"),
    _TASKS.c.generation == bindparam("b_generation"),
    _TASKS.c.state != TaskState.DONE.value,
    _TASKS.c.first_index <= bindparam("b_last"),
    _TASKS.c.stop_index > bindparam("b_first"),
)
_TASKS_DONE_NO_WORKER = (
    update(_TASKS)
    .where(
        _TASKS.c.experiment_id == bindparam("b_experiment_id"),
        _TASKS.c.generation == bindparam("b_generation"),
        _TASKS.c.batch == bindparam("b_batch"),
    )
    .values(state=TaskState.DONE.value)
)
_TASKS_DONE = _TASKS_DONE_NO_WORKER.values(worker=bindparam("b_worker"))


def no_results(size: int) -> bytes:
    """The ``evaluated`` bits of a generation of ``size`` individuals none of which has a
    result yet."""
    return bytes((size + 7) // 8)


def evaluated_mask(bits: bytes, size: int) -> np.ndarray:
    return np.unpackbits(np.frombuffer(bits, dtype=np.uint8), count=size).astype(bool)


class IndividualsMixin(SqlBase):
    """Individuals: chromosomes and fitness read back, results stored."""

    @property
    def _populations(self) -> PopulationCache:
        cache: PopulationCache | None = self.__dict__.get("_population_cache")
        if cache is None:
            cache = self.__dict__.setdefault("_population_cache", PopulationCache())
        return cache

    @retrying
    def get_chromosomes(self, experiment_id: str, generation: int) -> FloatArray:
        with self._read() as session:
            connection = session.connection()
            population = read_population(connection, self._populations, experiment_id, generation)
            if population is None:
                _size(connection, experiment_id, generation)  # NotFound if missing
                return frozen(np.zeros((0, 0)))
        return population[0]

    @retrying
    def get_fitness(self, experiment_id: str, generation: int) -> FloatArray:
        with self._read() as session:
            connection = session.connection()
            size = _size(connection, experiment_id, generation)
            results, _ = _stored_results(connection, experiment_id, generation)
        fitness = np.full(size, np.nan)
        for index, (result, _) in results.items():
            fitness[index] = result.fitness
        return frozen(fitness)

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
        with self._read() as session:
            connection = session.connection()
            population = read_population(connection, self._populations, experiment_id, generation)
            if population is None:
                return ()
            results, workers = _stored_results(connection, experiment_id, generation)
        chromosomes = population[0]
        indices = [i for i in range(len(chromosomes)) if not (only_unevaluated and i in results)]
        stop = None if limit is None else offset + limit
        return tuple(
            _record(experiment_id, generation, i, chromosomes[i], results.get(i), workers)
            for i in indices[offset:stop]
        )

    def record_results(
        self,
        experiment_id: str,
        generation: int,
        results: Sequence[EvaluationRecord],
        worker: str | None,
    ) -> int:
        return self._record_results(
            experiment_id, generation, result_params(results, worker), worker
        )

    @retrying
    def _record_results(
        self,
        experiment_id: str,
        generation: int,
        params: list[StoredResult],
        worker: str | None,
    ) -> int:
        key = {"b_experiment_id": experiment_id, "b_generation": generation}
        with self._write_connection() as connection:
            return self._store_results(connection, key, params, worker)

    def _store_results(
        self,
        connection: Connection,
        key: dict[str, Any],
        params: list[StoredResult],
        worker: str | None,
        *,
        count: bool = True,
    ) -> int:
        """Store the results not stored yet as one chunk, count them in their generation
        (unless ``count`` is False: its completion, in the same transaction, counts them),
        mark the tasks they finish done; how many were stored. Inside a write transaction;
        NotFound if the generation does not exist."""
        return self._store_batches(connection, key, [(params, worker)], count=count)[0]

    def _store_batches(
        self,
        connection: Connection,
        key: dict[str, Any],
        batches: Sequence[tuple[list[StoredResult], str | None]],
        *,
        count: bool = True,
        locked: tuple[int, np.ndarray] | None = None,
    ) -> list[int]:
        """`_store_results` for several batches of one generation, in order, as if one after
        the other, in one round of statements (one lock, one insert of their chunks, one
        update of the bits, one read of the open tasks, one update per worker that finished
        some); how many of each were stored.

        ``locked``: the generation's size and ``evaluated`` bits as the caller read them,
        locked, in this transaction; the bits are then set in that array, not written: the
        caller writes them (the generation's completion sets them in its own update)."""
        if locked is None:
            row = connection.execute(_LOCK_GENERATION, key).first()
            if row is None:
                raise NotFound("generation", f"{key['b_experiment_id']}/{key['b_generation']}")
            size, evaluated = row.size, evaluated_mask(row.evaluated, row.size)
        else:
            size, evaluated = locked
        was = evaluated.copy()
        stored: list[int] = []
        chunks: list[dict[str, Any]] = []
        spans: list[tuple[np.ndarray, int, int, str | None]] = []
        for params, worker in batches:
            indices = np.fromiter((p.index for p in params), dtype=np.int64, count=len(params))
            fresh = indices < size
            fresh[fresh] = ~evaluated[indices[fresh]]
            new = params if fresh.all() else [params[i] for i in np.flatnonzero(fresh).tolist()]
            stored.append(len(new))
            if not new:
                continue
            indices = indices[fresh]
            evaluated[indices] = True
            first, last = int(indices.min()), int(indices.max())
            spans.append((indices, first, last, worker))
            chunks.append(
                {
                    "experiment_id": key["b_experiment_id"],
                    "generation": key["b_generation"],
                    "first_index": first,
                    "count": len(new),
                    "data": result_codec.encode(new),
                    "evaluated_at": self._now(),
                    "worker": worker,
                }
            )
        if not chunks:
            return stored
        connection.execute(_CHUNKS.insert(), chunks)
        if locked is None:
            bits = {**key, "b_evaluated": np.packbits(evaluated).tobytes()}
            if count:
                connection.execute(_STORE_EVALUATED_AND_COUNT, {**bits, "b_stored": sum(stored)})
            else:
                connection.execute(STORE_EVALUATED, bits)
        span = {"b_first": min(s[1] for s in spans), "b_last": max(s[2] for s in spans)}
        open_tasks = list(connection.execute(_OPEN_TASKS, {**key, **span}))
        # Which batch finished each task: the first, in order, after which it is complete.
        finished: dict[str | None, list[int]] = {}
        done: set[int] = set()
        so_far = was
        for indices, first, last, worker in spans:
            so_far[indices] = True
            for task in open_tasks:
                if (
                    task.batch not in done
                    and task.first_index <= last
                    and task.stop_index > first
                    and so_far[task.first_index : task.stop_index].all()
                ):
                    done.add(task.batch)
                    finished.setdefault(worker, []).append(task.batch)
        for worker, finished_batches in finished.items():
            # One statement per task, of one compiled form (a list in IN would be compiled
            # again for each length).
            connection.execute(
                _TASKS_DONE if worker else _TASKS_DONE_NO_WORKER,
                [{**key, "b_batch": batch, "b_worker": worker} for batch in finished_batches],
            )
        return stored

    @retrying
    def best_individual(self, experiment_id: str) -> IndividualRecord | None:
        with self._read() as session:
            experiment = experiment_row(session, experiment_id)
            generation, index = experiment.best_generation, experiment.best_individual
        if generation is None or index is None:
            return None
        found = self.get_individuals(experiment_id, generation, limit=1, offset=index)
        return found[0] if found else None


def result_params(results: Sequence[EvaluationRecord], worker: str | None) -> list[StoredResult]:
    """The results checked and encoded outside the transaction, one per index (the first
    result for an index wins)."""
    if worker is not None:
        codec.check_text(worker, "worker", NAME_LENGTH)
    if isinstance(results, ResultBatch) and len(results):
        # One index each, in order, finite (the message was checked): no record per individual.
        check_index(results.first_index, "index")
        check_index(results.first_index + len(results) - 1, "index")
        if not np.isfinite(results.fitness).all():
            codec.check_finite(float(results.fitness[~np.isfinite(results.fitness)][0]), "fitness")
        return results.stored()
    params: dict[int, StoredResult] = {}
    for result in results:
        check_index(result.index, "index")
        if result.index not in params:
            params[result.index] = StoredResult(
                index=result.index,
                fitness=codec.check_finite(result.fitness, "fitness"),
                copy_fitness=codec.floats_to_bytes(result.copy_fitness),
                termination=codec.to_json_or_none(result.termination, "termination"),
                behaviour_share=codec.to_json_or_none(result.behaviour_share, "behaviour_share"),
            )
    return list(params.values())


_Workers = list[tuple[datetime | None, str | None]]


def _stored_results(
    connection: Connection, experiment_id: str, generation: int
) -> tuple[dict[int, tuple[StoredResult, int]], _Workers]:
    """Every stored result of the generation by index, with the position of its chunk's
    (evaluated_at, worker) in the list returned beside."""
    key = {"b_experiment_id": experiment_id, "b_generation": generation}
    results: dict[int, tuple[StoredResult, int]] = {}
    workers: _Workers = []
    for chunk in connection.execute(_CHUNKS_OF_GENERATION, key):
        for result in result_codec.decode(chunk.data):
            results[result.index] = (result, len(workers))
        workers.append((chunk.evaluated_at, chunk.worker))
    return results, workers


def _record(
    experiment_id: str,
    generation: int,
    index: int,
    chromosome: FloatArray,
    stored: tuple[StoredResult, int] | None,
    workers: _Workers,
) -> IndividualRecord:
    if stored is None:
        return IndividualRecord(
            experiment_id=experiment_id,
            generation=generation,
            index=index,
            chromosome=chromosome,
            fitness=None,
            copy_fitness=None,
            termination=None,
            behaviour_share=None,
            evaluated_at=None,
            worker=None,
        )
    result, chunk = stored
    evaluated_at, worker = workers[chunk]
    return IndividualRecord(
        experiment_id=experiment_id,
        generation=generation,
        index=index,
        chromosome=chromosome,
        fitness=result.fitness,
        copy_fitness=codec.bytes_to_floats(result.copy_fitness),
        termination=codec.from_json(result.termination),
        behaviour_share=codec.from_json(result.behaviour_share),
        evaluated_at=evaluated_at,
        worker=worker,
    )


def _size(connection: Connection, experiment_id: str, generation: int) -> int:
    key = {"b_experiment_id": experiment_id, "b_generation": generation}
    size = connection.execute(_GENERATION_SIZE, key).scalar_one_or_none()
    if size is None:
        raise NotFound("generation", f"{experiment_id}/{generation}")
    return int(size)
