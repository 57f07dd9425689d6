"""The storage contract, run against every backend (see conftest.py)."""

from __future__ import annotations

import dataclasses
import sqlite3
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from datetime import UTC, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import event, make_url, text
from sqlalchemy.exc import OperationalError

from server.storage import (
    QUANTILE_LEVELS,
    BestSoFar,
    Conflict,
    Dispatch,
    EvaluationRecord,
    ExperimentRecord,
    ExperimentStatus,
    GenerationStats,
    GenerationStatus,
    IncompleteGeneration,
    InvalidArgument,
    InvalidTransition,
    NextGeneration,
    NotFound,
    SqlStorage,
    TaskKey,
    TaskState,
    population_codec,
)
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED, GenerationTime
from server.storage.sql.individuals import result_params
from tests.server.storage.conftest import FakeClock

SPEC: dict[str, Any] = {"ga": {"population": 10, "generations": 5}, "sim": {"arena": "box"}}


def new_experiment(storage: SqlStorage, name: str = "demo", **kwargs: Any) -> ExperimentRecord:
    return storage.create_experiment(SPEC, seed=1234, name=name, **kwargs)


def population(n: int = 10, n_genes: int = 3, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, n_genes))


def results(indices: range | list[int], offset: float = 0.0) -> list[EvaluationRecord]:
    return [EvaluationRecord(index=i, fitness=float(i) + offset) for i in indices]


def evaluate_all(storage: SqlStorage, experiment_id: str, generation: int, n: int = 10) -> None:
    storage.record_results(experiment_id, generation, results(range(n)), worker="w")


@contextmanager
def failing_statement(
    storage: SqlStorage, prefix: str, error: Exception, times: int = 1
) -> Iterator[list[int]]:
    """Make the first ``times`` SQL statements starting with ``prefix`` raise ``error``.

    Yields a one-element list counting the statements that matched.
    """
    hits = [0]

    def fail(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        if statement.lstrip().upper().startswith(prefix.upper()):
            hits[0] += 1
            if hits[0] <= times:
                raise error

    event.listen(storage.engine, "before_cursor_execute", fail)
    try:
        yield hits
    finally:
        event.remove(storage.engine, "before_cursor_execute", fail)


# -- experiments -------------------------------------------------------------------------------


def test_created_experiment_reads_back_as_a_frozen_record(storage: SqlStorage) -> None:
    created = new_experiment(storage, owner="token-1")
    fetched = storage.get_experiment(created.id)

    assert fetched == created
    assert created.id.startswith("exp-") and len(created.id) == 16
    assert (created.spec, created.seed, created.owner) == (SPEC, 1234, "token-1")
    assert created.status == ExperimentStatus.QUEUED
    assert created.current_generation == 0 and created.best_fitness is None
    assert created.created_at.tzinfo is UTC
    with pytest.raises(dataclasses.FrozenInstanceError):
        created.name = "other"  # type: ignore[misc]


def test_unknown_experiment_raises_not_found(storage: SqlStorage) -> None:
    with pytest.raises(NotFound, match="exp-missing"):
        storage.get_experiment("exp-missing")
    with pytest.raises(NotFound):
        storage.set_status("exp-missing", ExperimentStatus.RUNNING)
    with pytest.raises(NotFound):
        storage.acquire_lease("exp-missing", "c1", 30)


def test_create_with_same_id_is_idempotent_and_a_different_spec_conflicts(
    storage: SqlStorage,
) -> None:
    first = new_experiment(storage, experiment_id="exp-fixed")
    assert new_experiment(storage, experiment_id="exp-fixed") == first
    with pytest.raises(Conflict, match="exp-fixed"):
        storage.create_experiment({"other": True}, 1234, "demo", experiment_id="exp-fixed")
    assert storage.list_experiments().total == 1


def test_spec_that_is_not_json_is_refused_with_the_field_named(storage: SqlStorage) -> None:
    with pytest.raises(InvalidArgument, match="spec"):
        storage.create_experiment({"bad": object()}, 1, "demo")
    with pytest.raises(InvalidArgument, match="seed"):
        storage.create_experiment(SPEC, -1, "demo")


def test_list_paginates_newest_first_and_filters_by_status_and_owner(
    storage: SqlStorage,
) -> None:
    ids = [
        new_experiment(storage, name=f"e{i}", owner="alice" if i % 2 else "bob").id
        for i in range(5)
    ]
    storage.set_status(ids[1], ExperimentStatus.RUNNING)
    storage.set_status(ids[3], ExperimentStatus.RUNNING)

    first = storage.list_experiments(limit=2)
    second = storage.list_experiments(limit=2, offset=2)
    last = storage.list_experiments(limit=2, offset=4)
    assert first.total == second.total == last.total == 5
    assert [e.id for e in first.items + second.items + last.items] == ids[::-1]

    running = storage.list_experiments(status=ExperimentStatus.RUNNING)
    assert (running.total, {e.id for e in running.items}) == (2, {ids[1], ids[3]})
    bobs_running = storage.list_experiments(status=ExperimentStatus.RUNNING, owner="bob")
    assert bobs_running.total == 0
    assert storage.list_experiments(owner="bob").total == 3
    with pytest.raises(InvalidArgument, match="limit"):
        storage.list_experiments(limit=0)


def test_status_transitions_are_enforced(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    with pytest.raises(InvalidTransition, match="'queued' to 'completed'"):
        storage.set_status(exp, ExperimentStatus.COMPLETED)

    running = storage.set_status(exp, ExperimentStatus.RUNNING)
    assert running.started_at is not None and running.finished_at is None
    assert storage.set_status(exp, ExperimentStatus.RUNNING) == running  # same status: no-op
    assert storage.set_status(exp, ExperimentStatus.PAUSED).status == ExperimentStatus.PAUSED
    with pytest.raises(InvalidTransition):
        storage.set_status(exp, ExperimentStatus.COMPLETED)
    resumed = storage.set_status(exp, ExperimentStatus.RUNNING)
    assert resumed.started_at == running.started_at

    done = storage.set_status(exp, ExperimentStatus.COMPLETED)
    assert done.finished_at is not None
    with pytest.raises(InvalidTransition, match="completed is final") as excinfo:
        storage.set_status(exp, ExperimentStatus.RUNNING)
    assert (excinfo.value.current, excinfo.value.requested) == ("completed", "running")
    assert storage.get_experiment(exp).status == ExperimentStatus.COMPLETED


def test_extending_reopens_a_completed_or_cancelled_experiment_only_from_the_spec_read(
    storage: SqlStorage,
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    with pytest.raises(InvalidTransition, match="'running' to 'running'"):
        storage.extend_experiment(
            exp,
            expected_spec=SPEC,
            spec={**SPEC, "more": 1},
            ga_state=None,
            status=ExperimentStatus.RUNNING,
        )
    storage.set_status(exp, ExperimentStatus.COMPLETED)
    longer = {**SPEC, "more": 1}
    with pytest.raises(Conflict, match="changed since it was read"):
        storage.extend_experiment(
            exp,
            expected_spec={"not": "it"},
            spec=longer,
            ga_state=None,
            status=ExperimentStatus.RUNNING,
        )
    state = {"generation": 3}
    again = storage.extend_experiment(
        exp, expected_spec=SPEC, spec=longer, ga_state=state, status=ExperimentStatus.RUNNING
    )
    assert (again.status, again.spec, again.ga_state) == (ExperimentStatus.RUNNING, longer, state)
    assert again.finished_at is None
    # A retry of the same extension changes nothing; a final status still is final to set_status.
    assert (
        storage.extend_experiment(
            exp, expected_spec=SPEC, spec=longer, ga_state=state, status=ExperimentStatus.RUNNING
        )
        == again
    )
    storage.set_status(exp, ExperimentStatus.CANCELLED)
    with pytest.raises(InvalidTransition):
        storage.set_status(exp, ExperimentStatus.RUNNING)
    with pytest.raises(InvalidTransition, match="'cancelled' to 'paused'"):
        storage.extend_experiment(
            exp, expected_spec=longer, spec=SPEC, ga_state=None, status=ExperimentStatus.PAUSED
        )


def test_failing_an_experiment_stores_the_error(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    failed = storage.set_status(exp, ExperimentStatus.FAILED, error="worker crashed: boom")
    assert (failed.status, failed.error) == (ExperimentStatus.FAILED, "worker crashed: boom")
    assert failed.finished_at is not None


def test_the_write_epoch_moves_after_every_write_even_a_refused_one_and_never_on_reads(
    storage: SqlStorage, database_url: str
) -> None:
    before = storage.write_epoch()
    exp = new_experiment(storage).id
    written = storage.write_epoch()
    assert written > before
    storage.get_experiment(exp)
    storage.list_experiments()
    storage.generation_history(exp)
    assert storage.write_epoch() == written
    with pytest.raises(InvalidTransition):
        storage.set_status(exp, ExperimentStatus.COMPLETED)  # rolled back: it moves all the same
    refused = storage.write_epoch()
    assert refused > written
    other = SqlStorage.from_url(database_url)  # another process's writes are not this one's
    try:
        other.set_status(exp, ExperimentStatus.PAUSED)
    finally:
        other.close()
    assert storage.write_epoch() == refused


def test_the_write_epoch_moves_after_each_write_of_a_runs_generations_and_results(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    stats = GenerationStats.from_fitness(np.arange(10.0))
    next_generation = _next_generation(exp, clock)
    writes = [
        lambda: storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=5),
        lambda: storage.record_results(exp, 0, results(range(10)), worker="w"),
        lambda: storage.complete_and_start_generation(exp, 0, stats, {}, None, next_generation),
        lambda: storage.record_results(exp, 1, results(range(10)), worker="w"),
        lambda: storage.complete_generation(exp, 1, stats, {}, None),
    ]
    for write in writes:
        before = storage.write_epoch()
        write()
        assert storage.write_epoch() > before


# -- leases ------------------------------------------------------------------------------------


def test_lease_is_exclusive_until_expiry_and_reacquirable_by_holder(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    assert storage.acquire_lease(exp, "coord-a", ttl_s=30)
    assert not storage.acquire_lease(exp, "coord-b", ttl_s=30)

    clock.advance(20)
    assert storage.acquire_lease(exp, "coord-a", ttl_s=30)  # extends to now + 30 s
    clock.advance(20)
    assert not storage.acquire_lease(exp, "coord-b", ttl_s=30)  # still inside the extension
    record = storage.get_experiment(exp)
    assert record.lease_owner == "coord-a"
    assert record.lease_expires_at is not None and record.lease_expires_at > clock.now


def test_expired_lease_can_be_taken_over(storage: SqlStorage, clock: FakeClock) -> None:
    exp = new_experiment(storage).id
    assert storage.acquire_lease(exp, "coord-a", ttl_s=30)
    clock.advance(31)
    assert storage.acquire_lease(exp, "coord-b", ttl_s=30)
    assert storage.get_experiment(exp).lease_owner == "coord-b"
    assert not storage.acquire_lease(exp, "coord-a", ttl_s=30)


def test_lease_is_released_only_by_its_holder(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.acquire_lease(exp, "coord-a", ttl_s=30)
    assert not storage.release_lease(exp, "coord-b")
    assert storage.release_lease(exp, "coord-a")
    assert not storage.release_lease(exp, "coord-a")
    assert storage.acquire_lease(exp, "coord-b", ttl_s=30)


def test_taking_over_moves_only_the_named_dead_holders_leases_never_a_live_siblings(
    storage: SqlStorage, clock: FakeClock
) -> None:
    # Three processes of one deployment on host h: h:1 ended (its lease still unexpired),
    # h:2 is alive, h:3 just started and holds the deployment's lock.
    dead, sibling, successor = "h:1:aaaa", "h:2:bbbb", "h:3:cccc"
    held_by_dead, held_by_sibling, free = (new_experiment(storage).id for _ in range(3))
    assert storage.acquire_lease(held_by_dead, dead, ttl_s=300)
    assert storage.acquire_lease(held_by_sibling, sibling, ttl_s=300)

    assert storage.take_over_leases([dead, "h:0:gone"], successor, ttl_s=30) == (held_by_dead,)

    assert storage.get_experiment(held_by_dead).lease_owner == successor
    assert not storage.acquire_lease(held_by_dead, dead, ttl_s=30)  # the old name is out
    # The sibling shares the deployment (host part) but not the name: it keeps advancing its
    # experiment alone, and the successor cannot take it before the lease expires.
    assert storage.get_experiment(held_by_sibling).lease_owner == sibling
    assert not storage.acquire_lease(held_by_sibling, successor, ttl_s=30)
    assert storage.get_experiment(free).lease_owner is None
    assert storage.take_over_leases([dead], successor, ttl_s=30) == ()  # nothing left of it
    assert storage.take_over_leases([], successor, ttl_s=30) == ()
    clock.advance(31)  # the successor's lease expires like any other
    assert storage.acquire_lease(held_by_dead, sibling, ttl_s=30)


def test_concurrent_lease_acquisition_has_exactly_one_winner(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    owners = [f"coord-{i}" for i in range(8)]
    barrier = threading.Barrier(len(owners))

    def attempt(owner: str) -> bool:
        barrier.wait()
        return storage.acquire_lease(exp, owner, ttl_s=60)

    with ThreadPoolExecutor(len(owners)) as pool:
        won = list(pool.map(attempt, owners))
    assert sum(won) == 1
    assert storage.get_experiment(exp).lease_owner == owners[won.index(True)]


def test_experiments_needing_work_are_active_and_not_leased_by_others(
    storage: SqlStorage, clock: FakeClock
) -> None:
    queued, running, paused, leased = (new_experiment(storage, name=n).id for n in "abcd")
    storage.set_status(running, ExperimentStatus.RUNNING)
    storage.set_status(paused, ExperimentStatus.PAUSED)
    storage.acquire_lease(leased, "coord-b", ttl_s=30)

    assert [e.id for e in storage.experiments_needing_work("coord-a")] == [queued, running]
    assert [e.id for e in storage.experiments_needing_work("coord-b")] == [queued, running, leased]
    clock.advance(31)
    assert leased in {e.id for e in storage.experiments_needing_work("coord-a")}


# -- generations and individuals ---------------------------------------------------------------


def test_chromosome_round_trip_is_bit_exact(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    awkward = [0.1, 1 / 3, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, np.pi]
    chromosomes = np.vstack([np.array(awkward), population(9, len(awkward), seed=7)])
    storage.start_generation(exp, 0, seed=99, chromosomes=chromosomes, batch_size=4)
    copies = np.array([np.nextafter(1.0, 2.0), -1e-300, 12345.678901234567])
    storage.record_results(
        exp,
        0,
        [EvaluationRecord(0, fitness=float(np.nextafter(0.5, 1.0)), copy_fitness=copies)],
        "w",
    )

    individuals = storage.get_individuals(exp, 0)
    stored = np.vstack([ind.chromosome for ind in individuals])
    assert stored.dtype == np.float64 and stored.shape == chromosomes.shape
    assert stored.tobytes() == chromosomes.astype(np.float64).tobytes()
    assert np.signbit(individuals[0].chromosome[2])  # -0.0 survives
    assert individuals[0].fitness == float(np.nextafter(0.5, 1.0))
    assert individuals[0].copy_fitness is not None
    assert individuals[0].copy_fitness.tobytes() == copies.tobytes()
    assert not individuals[0].chromosome.flags.writeable


def test_generation_arrays_are_what_get_individuals_returns(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    chromosomes = population(10, n_genes=4, seed=3)
    chromosomes[0, 1] = -0.0
    storage.start_generation(exp, 0, seed=5, chromosomes=chromosomes, batch_size=4)
    fitness = storage.get_fitness(exp, 0)
    assert fitness.shape == (10,) and np.isnan(fitness).all()

    storage.record_results(exp, 0, results([7, 2], offset=0.25), worker="w")
    stored = storage.get_chromosomes(exp, 0)
    fitness = storage.get_fitness(exp, 0)
    individuals = storage.get_individuals(exp, 0)
    assert stored.dtype == np.float64 and stored.shape == (10, 4)
    assert stored.tobytes() == np.vstack([i.chromosome for i in individuals]).tobytes()
    assert np.signbit(stored[0, 1])
    expected = [np.nan if i.fitness is None else i.fitness for i in individuals]
    np.testing.assert_array_equal(fitness, expected)  # NaN where not evaluated
    assert fitness[7] == 7.25 and fitness[2] == 2.25
    assert not stored.flags.writeable and not fitness.flags.writeable


def test_generation_arrays_of_a_missing_generation_raise_not_found(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    for read in (storage.get_chromosomes, storage.get_fitness):
        with pytest.raises(NotFound):
            read(exp, 1)
        with pytest.raises(NotFound):
            read("exp-missing", 0)


def test_start_generation_creates_individuals_and_tasks_in_batches(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    generation = storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)

    assert (generation.size, generation.seed, generation.evaluations) == (10, 5, 0)
    assert generation.status == GenerationStatus.PENDING
    tasks = storage.tasks_for_generation(exp, 0)
    assert [(t.batch, t.first_index, t.stop_index) for t in tasks] == [
        (0, 0, 4),
        (1, 4, 8),
        (2, 8, 10),
    ]
    assert {(t.state, t.attempts) for t in tasks} == {(TaskState.PENDING, 0)}
    assert [ind.index for ind in storage.get_individuals(exp, 0)] == list(range(10))
    assert [ind.index for ind in storage.get_individuals(exp, 0, limit=3, offset=4)] == [4, 5, 6]


def test_start_generation_is_idempotent(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    original = population(10, seed=1)
    first = storage.start_generation(exp, 0, seed=5, chromosomes=original, batch_size=4)
    again = storage.start_generation(
        exp, 0, seed=5, chromosomes=population(12, seed=2), batch_size=3
    )

    assert again == first
    assert len(storage.tasks_for_generation(exp, 0)) == 3
    stored = np.vstack([ind.chromosome for ind in storage.get_individuals(exp, 0)])
    np.testing.assert_array_equal(stored, original)


def test_start_generation_is_atomic(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    with (
        failing_statement(storage, "INSERT INTO evaluation_tasks", RuntimeError("crash")) as hits,
        pytest.raises(RuntimeError, match="crash"),
    ):
        storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    assert hits[0] == 1  # it failed after the generation and its individuals were inserted

    with pytest.raises(NotFound):
        storage.get_generation(exp, 0)
    assert storage.get_individuals(exp, 0) == ()
    assert storage.tasks_for_generation(exp, 0) == ()

    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    assert len(storage.get_individuals(exp, 0)) == 10


def test_start_generation_refuses_to_skip_ahead_or_to_run_a_finished_experiment(
    storage: SqlStorage,
) -> None:
    exp = new_experiment(storage).id
    with pytest.raises(Conflict, match="next one is 0"):
        storage.start_generation(exp, 1, seed=5, chromosomes=population(4), batch_size=2)
    storage.set_status(exp, ExperimentStatus.CANCELLED)
    with pytest.raises(Conflict, match="cancelled"):
        storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=2)
    with pytest.raises(InvalidArgument, match="not finite"):
        storage.start_generation(exp, 0, 5, np.array([[1.0, np.nan]]), batch_size=2)


def test_duplicate_or_late_result_is_ignored_and_first_fitness_kept(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=5)

    assert storage.record_results(exp, 0, results(range(5)), worker="w1") == 5
    assert storage.record_results(exp, 0, results(range(5), offset=100), worker="w2") == 0
    assert storage.record_results(exp, 0, results(range(3, 7), offset=100), worker="w2") == 2
    assert storage.record_results(exp, 0, results([99]), worker="w2") == 0  # outside the generation

    individuals = storage.get_individuals(exp, 0)
    assert [ind.fitness for ind in individuals[:7]] == [0, 1, 2, 3, 4, 105, 106]
    assert [ind.worker for ind in individuals[:7]] == ["w1"] * 5 + ["w2"] * 2
    assert all(ind.evaluated_at is not None for ind in individuals[:7])
    assert storage.get_generation(exp, 0).evaluations == 7
    assert [ind.index for ind in storage.get_individuals(exp, 0, only_unevaluated=True)] == [
        7,
        8,
        9,
    ]


def test_concurrent_duplicate_results_store_each_fitness_once(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(20), batch_size=5)
    workers = [f"w{i}" for i in range(6)]
    barrier = threading.Barrier(len(workers))

    def deliver(worker: str) -> int:
        barrier.wait()
        return storage.record_results(exp, 0, results(range(20), offset=len(worker)), worker)

    with ThreadPoolExecutor(len(workers)) as pool:
        stored = list(pool.map(deliver, workers))
    assert sum(stored) == 20
    assert storage.get_generation(exp, 0).evaluations == 20
    assert {t.state for t in storage.tasks_for_generation(exp, 0)} == {TaskState.DONE}


def test_results_mark_tasks_done_once_all_their_individuals_are_evaluated(
    storage: SqlStorage,
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.record_results(exp, 0, results([0, 1, 2, 3, 4, 5]), worker="w1")

    states = [t.state for t in storage.tasks_for_generation(exp, 0)]
    assert states == [TaskState.DONE, TaskState.PENDING, TaskState.PENDING]
    assert storage.tasks_for_generation(exp, 0)[0].worker == "w1"


def test_results_for_a_missing_generation_raise_not_found(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    with pytest.raises(NotFound, match="generation"):
        storage.record_results(exp, 0, results(range(2)), worker="w1")


def test_complete_generation_writes_stats_state_and_best_together(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    stats = GenerationStats.from_fitness(np.arange(10.0), wall_s=1.5)
    with pytest.raises(IncompleteGeneration, match="10 unevaluated"):
        storage.complete_generation(exp, 0, stats, {"rng": [1, 2]}, BestSoFar(9.0, 0, 9))

    evaluate_all(storage, exp, 0)
    done = storage.complete_generation(exp, 0, stats, {"rng": [1, 2]}, BestSoFar(9.0, 0, 9))
    assert done.status == GenerationStatus.COMPLETE
    assert (done.best, done.mean, done.min, done.wall_s) == (9.0, 4.5, 0.0, 1.5)
    experiment = storage.get_experiment(exp)
    assert experiment.ga_state == {"rng": [1, 2]}
    assert experiment.current_generation == 1
    assert (experiment.best_fitness, experiment.best_generation, experiment.best_individual) == (
        9.0,
        0,
        9,
    )
    best = storage.best_individual(exp)
    assert best is not None and best.index == 9 and best.fitness == 9.0

    # Idempotent: a repeated call (e.g. after a crash) changes nothing.
    other = GenerationStats(best=0, mean=0, min=0, std=0)
    assert storage.complete_generation(exp, 0, other, {"rng": [0]}, None) == done
    assert storage.get_experiment(exp).ga_state == {"rng": [1, 2]}
    assert [g.generation for g in storage.generation_history(exp)] == [0]

    storage.start_generation(exp, 1, seed=6, chromosomes=population(10), batch_size=4)
    assert [g.status for g in storage.generation_history(exp)] == [
        GenerationStatus.COMPLETE,
        GenerationStatus.PENDING,
    ]


def test_a_generation_completes_when_its_last_result_is_committed_while_completion_waits(
    storage: SqlStorage,
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=5)
    storage.record_results(exp, 0, results(range(9)), worker="w")
    stats = GenerationStats.from_fitness(np.arange(10.0))
    key = {"b_experiment_id": exp, "b_generation": 0}
    # Another writer stores the last result, holding the generation's row (on SQLite: the
    # database) until it commits; the completion asked for meanwhile waits for it.
    with storage.engine.connect() as other, ThreadPoolExecutor(1) as pool:
        transaction = other.begin()
        last = result_params(results([9]), "w")
        assert storage._store_results(other, key, last, "w") == 1
        done = pool.submit(storage.complete_generation, exp, 0, stats, {}, None)
        _wait_until_a_statement_waits_for_a_lock(storage)
        assert not done.done()
        transaction.commit()
        assert done.result(timeout=60).status == GenerationStatus.COMPLETE
    assert storage.get_generation(exp, 0).evaluations == 10


def _wait_until_a_statement_waits_for_a_lock(storage: SqlStorage) -> None:
    """On Postgres, until a backend waits for a row lock; on SQLite (no such view), a while."""
    if storage.engine.dialect.name != "postgresql":
        time.sleep(0.5)
        return
    waiting = text(
        "SELECT count(*) FROM pg_stat_activity "
        "WHERE datname = current_database() AND wait_event_type = 'Lock'"
    )
    deadline = time.monotonic() + 30
    with storage.engine.connect() as connection:
        while not connection.execute(waiting).scalar_one():
            assert time.monotonic() < deadline, "the completion never waited for the lock"
            connection.rollback()
            time.sleep(0.02)


def test_complete_generation_stores_the_fitness_quantiles(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    fitness = np.random.default_rng(4).gamma(2.0, 1.0, 10)
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.record_results(
        exp, 0, [EvaluationRecord(i, float(f)) for i, f in enumerate(fitness)], worker="w"
    )
    stats = GenerationStats.from_fitness(fitness)
    done = storage.complete_generation(exp, 0, stats, {}, None)

    expected = tuple(np.quantile(fitness, QUANTILE_LEVELS).tolist())
    assert done.quantiles == expected
    assert storage.generation_history(exp)[0].quantiles == expected
    assert storage.get_generation(exp, 0).quantiles == expected


def test_complete_generation_without_quantiles_stores_none_and_checks_their_count(
    storage: SqlStorage,
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    evaluate_all(storage, exp, 0)
    wrong = dataclasses.replace(GenerationStats.from_fitness(np.arange(10.0)), quantiles=(1.0,))
    with pytest.raises(InvalidArgument, match=r"stats.quantiles has 1 values"):
        storage.complete_generation(exp, 0, wrong, {}, None)
    infinite = dataclasses.replace(wrong, quantiles=(0.0, 1.0, float("inf"), 3.0, 4.0))
    with pytest.raises(InvalidArgument, match=r"stats.quantiles\[0.5\]=inf"):
        storage.complete_generation(exp, 0, infinite, {}, None)

    plain = GenerationStats(best=9.0, mean=4.5, min=0.0, std=1.0)
    assert storage.complete_generation(exp, 0, plain, {}, None).quantiles is None
    assert storage.get_generation(exp, 0).quantiles is None


def _next_generation(
    experiment_id: str, clock: FakeClock, n: int = 10, batch_size: int = 4, generation: int = 1
) -> NextGeneration:
    batches = -(-n // batch_size)
    dispatches = tuple(
        Dispatch(
            TaskKey(experiment_id, generation, b),
            f"job-{generation}-{b}",
            clock.now + timedelta(seconds=10 + b),
        )
        for b in range(batches)
    )
    return NextGeneration(7, population(n, seed=3), batch_size, dispatches)


def test_complete_and_start_writes_the_boundary_with_the_new_tasks_dispatched(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    evaluate_all(storage, exp, 0)
    stats = GenerationStats.from_fitness(np.arange(10.0), wall_s=1.5)
    upcoming = _next_generation(exp, clock)

    started = storage.complete_and_start_generation(
        exp, 0, stats, {"rng": [3]}, BestSoFar(9.0, 0, 9), upcoming
    )

    assert started is not None
    assert (started.generation, started.seed, started.size) == (1, 7, 10)
    assert started.status == GenerationStatus.EVALUATING
    assert storage.get_generation(exp, 1) == started
    done = storage.get_generation(exp, 0)
    assert done.status == GenerationStatus.COMPLETE and done.best == 9.0 and done.wall_s == 1.5
    experiment = storage.get_experiment(exp)
    assert experiment.current_generation == 1 and experiment.ga_state == {"rng": [3]}
    assert experiment.best_fitness == 9.0
    np.testing.assert_array_equal(storage.get_chromosomes(exp, 1), population(10, seed=3))
    tasks = storage.tasks_for_generation(exp, 1)
    assert [(t.first_index, t.stop_index) for t in tasks] == [(0, 4), (4, 8), (8, 10)]
    assert [(t.state, t.attempts, t.job_id) for t in tasks] == [
        (TaskState.DISPATCHED, 1, f"job-1-{b}") for b in range(3)
    ]
    assert [t.deadline for t in tasks] == [d.deadline for d in upcoming.dispatches]
    # Nothing is due until the deadlines pass; then the tasks come back as any dispatch does.
    assert storage.pending_or_expired_tasks(exp, 1, clock.now) == ()
    later = clock.now + timedelta(seconds=60)
    assert len(storage.pending_or_expired_tasks(exp, 1, later)) == 3


def test_complete_and_start_leaves_an_existing_next_generation_as_stored(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    evaluate_all(storage, exp, 0)
    stats = GenerationStats.from_fitness(np.arange(10.0))
    storage.complete_generation(exp, 0, stats, {"rng": [1]}, None)
    storage.start_generation(exp, 1, seed=6, chromosomes=population(10, seed=9), batch_size=5)

    again = storage.complete_and_start_generation(
        exp, 0, stats, {"rng": [2]}, None, _next_generation(exp, clock)
    )

    assert again is None
    assert storage.get_generation(exp, 1).seed == 6
    np.testing.assert_array_equal(storage.get_chromosomes(exp, 1), population(10, seed=9))
    tasks = storage.tasks_for_generation(exp, 1)
    assert [(t.state, t.attempts, t.job_id) for t in tasks] == [(TaskState.PENDING, 0, None)] * 2
    assert storage.get_experiment(exp).ga_state == {"rng": [1]}  # completion was already stored


def test_complete_and_start_writes_nothing_when_any_part_fails(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    stats = GenerationStats.from_fitness(np.arange(10.0))
    upcoming = _next_generation(exp, clock)
    with pytest.raises(IncompleteGeneration):
        storage.complete_and_start_generation(exp, 0, stats, {}, None, upcoming)
    evaluate_all(storage, exp, 0)
    wrong_count = dataclasses.replace(upcoming, dispatches=upcoming.dispatches[:2])
    with pytest.raises(InvalidArgument, match="2 dispatches for 3 tasks"):
        storage.complete_and_start_generation(exp, 0, stats, {}, None, wrong_count)
    swapped = dataclasses.replace(upcoming, dispatches=upcoming.dispatches[::-1])
    with pytest.raises(InvalidArgument, match="one per task, in order"):
        storage.complete_and_start_generation(exp, 0, stats, {}, None, swapped)
    with (
        failing_statement(storage, "INSERT INTO evaluation_tasks", RuntimeError("crash")),
        pytest.raises(RuntimeError, match="crash"),
    ):
        storage.complete_and_start_generation(exp, 0, stats, {}, None, upcoming)

    assert storage.get_generation(exp, 0).status != GenerationStatus.COMPLETE
    assert storage.get_experiment(exp).current_generation == 0
    with pytest.raises(NotFound):
        storage.get_generation(exp, 1)
    assert storage.complete_and_start_generation(exp, 0, stats, {}, None, upcoming) is not None


def test_complete_and_start_stores_the_last_results_in_the_same_transaction(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.record_results(exp, 0, results(range(8)), worker="w")
    stats = GenerationStats.from_fitness(np.arange(10.0))

    started = storage.complete_and_start_generation(
        exp,
        0,
        stats,
        {},
        None,
        _next_generation(exp, clock),
        last_results=results([8, 9]),
        worker="last",
    )

    assert started is not None and started.generation == 1
    done = storage.get_generation(exp, 0)
    assert done.status == GenerationStatus.COMPLETE and done.evaluations == 10
    np.testing.assert_array_equal(storage.get_fitness(exp, 0), np.arange(10.0))
    tasks = storage.tasks_for_generation(exp, 0)
    assert [(t.state, t.worker) for t in tasks] == [
        (TaskState.DONE, "w"),
        (TaskState.DONE, "w"),
        (TaskState.DONE, "last"),
    ]


@pytest.mark.parametrize("why", ["paused", "already stored"])
def test_complete_and_start_with_last_results_writes_nothing_unless_all_are_new_and_it_runs(
    storage: SqlStorage, clock: FakeClock, why: str
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.record_results(exp, 0, results(range(9)), worker="w")
    if why == "paused":
        storage.set_status(exp, ExperimentStatus.PAUSED)
    stats = GenerationStats.from_fitness(np.arange(10.0))
    with pytest.raises(Conflict, match="not running" if why == "paused" else "stored already"):
        storage.complete_and_start_generation(
            exp,
            0,
            stats,
            {},
            None,
            _next_generation(exp, clock),
            last_results=results([8, 9] if why == "already stored" else [9]),
            worker="last",
        )

    assert storage.get_generation(exp, 0).evaluations == 9
    assert storage.get_generation(exp, 0).status != GenerationStatus.COMPLETE
    with pytest.raises(NotFound):
        storage.get_generation(exp, 1)


def test_complete_and_start_stores_earlier_held_results_with_their_own_workers(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    stats = GenerationStats.from_fitness(np.arange(10.0))

    started = storage.complete_and_start_generation(
        exp,
        0,
        stats,
        {},
        None,
        _next_generation(exp, clock),
        last_results=results([8, 9]),
        worker="last",
        earlier_results=[(results(range(4)), "first"), (results(range(4, 8)), "second")],
    )

    assert started is not None and started.generation == 1
    assert storage.get_generation(exp, 0).evaluations == 10
    np.testing.assert_array_equal(storage.get_fitness(exp, 0), np.arange(10.0))
    tasks = storage.tasks_for_generation(exp, 0)
    assert [(t.state, t.worker) for t in tasks] == [
        (TaskState.DONE, "first"),
        (TaskState.DONE, "second"),
        (TaskState.DONE, "last"),
    ]
    assert [i.worker for i in storage.get_individuals(exp, 0)] == (
        ["first"] * 4 + ["second"] * 4 + ["last"] * 2
    )


def test_complete_and_start_writes_nothing_when_an_earlier_held_result_was_stored_already(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.record_results(exp, 0, results(range(4)), worker="copy")
    stats = GenerationStats.from_fitness(np.arange(10.0))
    with pytest.raises(Conflict, match="stored already"):
        storage.complete_and_start_generation(
            exp,
            0,
            stats,
            {},
            None,
            _next_generation(exp, clock),
            last_results=results([8, 9]),
            worker="last",
            earlier_results=[(results(range(4, 8)), "second"), (results(range(4)), "first")],
        )
    assert storage.get_generation(exp, 0).evaluations == 4
    assert [t.worker for t in storage.tasks_for_generation(exp, 0)] == ["copy", None, None]
    with pytest.raises(NotFound):
        storage.get_generation(exp, 1)


def test_best_individual_is_none_before_any_generation_completes(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    assert storage.best_individual(exp) is None
    assert storage.generation_history(exp) == ()


# -- tasks and rejections ----------------------------------------------------------------------


def test_dispatch_counts_attempts_once_per_job_and_expired_tasks_come_back(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    keys = [TaskKey(exp, 0, 0), TaskKey(exp, 0, 1)]
    deadline = clock.now + timedelta(seconds=60)

    assert storage.mark_dispatched(keys, "job-1", deadline) == 2
    assert storage.mark_dispatched(keys, "job-1", deadline) == 0  # repeated call: no-op
    assert storage.get_generation(exp, 0).status == GenerationStatus.EVALUATING
    assert [t.batch for t in storage.pending_or_expired_tasks(exp, 0)] == [2]

    later = deadline + timedelta(seconds=1)
    assert [t.batch for t in storage.pending_or_expired_tasks(exp, 0, now=later)] == [0, 1, 2]
    storage.record_results(exp, 0, results(range(4)), worker="w1")
    assert [t.batch for t in storage.pending_or_expired_tasks(exp, 0, now=later)] == [1, 2]

    assert storage.mark_dispatched(keys, "job-2", later + timedelta(seconds=60)) == 1  # 0 is done
    by_batch = {t.batch: t for t in storage.tasks_for_generation(exp, 0)}
    assert (by_batch[0].state, by_batch[0].attempts, by_batch[0].job_id) == (
        TaskState.DONE,
        1,
        "job-1",
    )
    assert (by_batch[1].state, by_batch[1].attempts, by_batch[1].job_id) == (
        TaskState.DISPATCHED,
        2,
        "job-2",
    )
    assert by_batch[1].deadline == later + timedelta(seconds=60)


def test_jobs_dispatched_together_get_their_own_job_and_deadline(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    soon, later = clock.now + timedelta(seconds=30), clock.now + timedelta(seconds=90)
    dispatches = [
        Dispatch(TaskKey(exp, 0, 0), "job-a", soon),
        Dispatch(TaskKey(exp, 0, 2), "job-c", later),
    ]

    assert storage.mark_jobs_dispatched(dispatches) == 2
    assert storage.mark_jobs_dispatched(dispatches) == 0  # repeated call: no-op
    assert storage.mark_jobs_dispatched([]) == 0
    assert storage.get_generation(exp, 0).status == GenerationStatus.EVALUATING
    by_batch = {t.batch: t for t in storage.tasks_for_generation(exp, 0)}
    assert [(by_batch[b].state, by_batch[b].attempts) for b in (0, 1, 2)] == [
        (TaskState.DISPATCHED, 1),
        (TaskState.PENDING, 0),
        (TaskState.DISPATCHED, 1),
    ]
    assert (by_batch[0].job_id, by_batch[0].deadline) == ("job-a", soon)
    assert (by_batch[2].job_id, by_batch[2].deadline) == ("job-c", later)
    assert [t.batch for t in storage.pending_or_expired_tasks(exp, 0, now=soon)] == [1]
    after = soon + timedelta(seconds=1)
    assert [t.batch for t in storage.pending_or_expired_tasks(exp, 0, now=after)] == [0, 1]

    storage.record_results(exp, 0, results(range(4)), worker="w1")  # batch 0 is done
    redispatch = [
        Dispatch(TaskKey(exp, 0, 0), "job-a2", later),
        Dispatch(TaskKey(exp, 0, 1), "job-b", later),
    ]
    assert storage.mark_jobs_dispatched(redispatch) == 1
    by_batch = {t.batch: t for t in storage.tasks_for_generation(exp, 0)}
    assert (by_batch[0].state, by_batch[0].job_id) == (TaskState.DONE, "job-a")
    assert (by_batch[1].attempts, by_batch[1].job_id) == (1, "job-b")
    with pytest.raises(NotFound):
        storage.mark_jobs_dispatched([Dispatch(TaskKey(exp, 1, 0), "job-x", later)])
    with pytest.raises(InvalidArgument):
        storage.mark_jobs_dispatched(
            [Dispatch(TaskKey(exp, 0, 1), "job-y", later.replace(tzinfo=None))]
        )


def test_extend_deadline_moves_only_the_deadline_of_the_same_job(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=4)
    key = TaskKey(exp, 0, 0)
    first = clock.now + timedelta(seconds=5)
    storage.mark_dispatched([key], "job-1", first)
    later = first + timedelta(seconds=30)

    assert storage.extend_deadline(key, "job-1", later) is True
    (task,) = storage.tasks_for_generation(exp, 0)
    assert (task.deadline, task.attempts, task.job_id) == (later, 1, "job-1")
    assert not storage.pending_or_expired_tasks(exp, 0, now=first + timedelta(seconds=1))

    assert storage.extend_deadline(key, "job-0", later + timedelta(hours=1)) is False  # stale id
    storage.record_results(exp, 0, results(range(4)), worker="w1")
    assert storage.extend_deadline(key, "job-1", later + timedelta(hours=1)) is False  # done
    (task,) = storage.tasks_for_generation(exp, 0)
    assert task.deadline == later


def test_every_rejected_result_is_counted_with_its_dispatch_attempt(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    storage.mark_dispatched([TaskKey(exp, 0, 1)], "job-1", clock.now + timedelta(seconds=5))

    assert storage.record_rejected(exp, 0, 1, "fitness is NaN", worker="w1")
    assert storage.record_rejected(exp, 0, 1, "fitness is NaN", worker="w1")  # counted again
    storage.mark_dispatched([TaskKey(exp, 0, 1)], "job-2", clock.now + timedelta(seconds=5))
    assert storage.record_rejected(exp, 0, 1, "wrong chromosome count")

    assert storage.count_rejected(exp) == 3
    assert storage.count_rejected(exp, generation=0) == 3
    assert storage.count_rejected(exp, generation=1) == 0
    rejected = storage.rejected_results(exp)
    assert [(r.attempt, r.reason, r.kind) for r in rejected] == [
        (2, "wrong chromosome count", "invalid"),
        (1, "fitness is NaN", "invalid"),
        (1, "fitness is NaN", "invalid"),
    ]
    with pytest.raises(NotFound):
        storage.count_rejected("exp-missing")


def test_twenty_forgeries_for_one_batch_under_twenty_names_count_twenty_per_name_and_reason(
    storage: SqlStorage,
) -> None:
    # The red team's case: forgeries spend no attempt, so all twenty share one dispatch
    # attempt; the old key (generation, batch, attempt) kept one of them.
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=4)
    storage.record_rejected(exp, 0, 0, f"{VERIFICATION_FAILED}: individual 0", worker="m0")
    for n in range(1, 20):
        storage.record_rejected(exp, 0, 0, f"{QUARANTINED_WORKER} 'm{n}'", worker=f"m{n}")
    storage.record_rejected(exp, 0, 0, f"{QUARANTINED_WORKER} 'm0'", worker="m0")
    storage.record_rejected(exp, 0, 0, "not JSON")  # no worker name could be read

    assert storage.count_rejected(exp) == 22
    assert storage.count_rejected_by_kind(exp) == {
        "verification": 1,
        "quarantined": 20,
        "invalid": 1,
    }
    workers, tallies = storage.rejection_tallies(exp, limit=3)
    assert workers == 21  # m0 ... m19 and the nameless one
    assert [(t.worker, t.total, dict(t.by_kind)) for t in tallies] == [
        ("m0", 2, {"quarantined": 1, "verification": 1}),
        (None, 1, {"invalid": 1}),
        ("m1", 1, {"quarantined": 1}),
    ]
    _, everyone = storage.rejection_tallies(exp, limit=100)
    assert sum(t.total for t in everyone) == 22
    other = new_experiment(storage).id
    assert storage.count_rejected_by_kind(other) == dict.fromkeys(
        ("verification", "quarantined", "invalid"), 0
    )
    assert storage.rejection_tallies(other) == (0, ())
    assert storage.count_rejected_by_kind()["quarantined"] == 20
    with pytest.raises(NotFound):
        storage.rejection_tallies("exp-missing")


def test_rejections_are_counted_over_all_experiments_by_the_start_of_their_reason(
    storage: SqlStorage,
) -> None:
    first, second = new_experiment(storage).id, new_experiment(storage).id
    for exp in (first, second):
        storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=1)
    storage.record_rejected(first, 0, 0, f"{VERIFICATION_FAILED}: fitness 75.0, not 4.46")
    storage.record_rejected(second, 0, 1, f"{VERIFICATION_FAILED}: copy 0")
    storage.record_rejected(second, 0, 2, f"{QUARANTINED_WORKER} 'mallory:1'")
    storage.record_rejected(second, 0, 3, "fitness is NaN")

    assert storage.count_rejected_total() == 4
    assert storage.count_rejected_total(reason_prefix=VERIFICATION_FAILED) == 2
    assert storage.count_rejected_total(reason_prefix=QUARANTINED_WORKER) == 1
    assert storage.count_rejected_total(reason_prefix="100%_") == 0  # no LIKE wildcards


def test_a_worker_is_quarantined_once_per_experiment_and_listed_newest_first(
    storage: SqlStorage, clock: FakeClock
) -> None:
    first, second = new_experiment(storage).id, new_experiment(storage).id

    assert storage.quarantine_worker(first, "mallory:1", 0, 2, "fitness 75.0, not 4.46")
    assert not storage.quarantine_worker(first, "mallory:1", 1, 0, "a later lie")  # first wins
    clock.advance(1)
    assert storage.quarantine_worker(second, "mallory:1", 3, 1, "copy 0 differs")
    clock.advance(1)
    assert storage.quarantine_worker(first, "eve:7", 0, 0, "termination differs")

    listed = storage.quarantined_workers(first)
    assert [(q.worker, q.generation, q.batch, q.reason) for q in listed] == [
        ("eve:7", 0, 0, "termination differs"),
        ("mallory:1", 0, 2, "fitness 75.0, not 4.46"),
    ]
    assert all(q.experiment_id == first for q in listed)
    assert [(q.experiment_id, q.worker) for q in storage.quarantined_workers()] == [
        (first, "eve:7"),
        (second, "mallory:1"),
        (first, "mallory:1"),
    ]
    assert storage.quarantined_workers(new_experiment(storage).id) == ()
    with pytest.raises(NotFound):
        storage.quarantine_worker("exp-missing", "mallory:1", 0, 0, "lie")
    with pytest.raises(NotFound):
        storage.quarantined_workers("exp-missing")


def test_writes_are_retried_as_a_whole_after_a_dropped_connection(storage: SqlStorage) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)
    dropped = OperationalError("UPDATE", {}, Exception("server closed the connection"))
    dropped.connection_invalidated = True

    # The task update runs after the individuals were written: the first attempt rolls back
    # entirely and the retry writes everything again, exactly once.
    with failing_statement(storage, "UPDATE evaluation_tasks", dropped) as hits:
        stored = storage.record_results(exp, 0, results(range(4)), worker="w1")
    assert hits[0] == 2
    assert stored == 4
    assert storage.get_generation(exp, 0).evaluations == 4
    assert storage.tasks_for_generation(exp, 0)[0].state == TaskState.DONE


def test_checkpoint_moves_committed_writes_into_the_database_file(
    storage: SqlStorage, database_url: str, tmp_path: Any
) -> None:
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(10), batch_size=4)

    storage.checkpoint()

    assert storage.get_generation(exp, 0).size == 10
    if storage.engine.dialect.name != "sqlite":
        return  # nothing to do elsewhere; the call must still be harmless
    # The database file on its own, without its write-ahead log, now holds the generation.
    database = make_url(database_url).database
    assert database is not None
    alone = tmp_path / "alone.sqlite"
    alone.write_bytes(Path(database).read_bytes())
    with sqlite3.connect(alone) as connection:
        rows = connection.execute("SELECT size FROM generations WHERE experiment_id = ?", (exp,))
        assert rows.fetchall() == [(10,)]


def test_every_generation_reads_back_bit_for_bit_across_keyframes_with_a_cold_cache(
    storage: SqlStorage, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(population_codec, "KEYFRAME_INTERVAL", 3)
    exp = new_experiment(storage).id
    rng = np.random.default_rng(4)
    populations = [population(12, 40)]
    for _ in range(7):  # each generation mostly copies rows of the one before
        parents = populations[-1]
        children = parents[rng.integers(0, 12, 12)].copy()
        children[rng.random(children.shape) < 0.1] += 1.0
        populations.append(children)
    for generation, chromosomes in enumerate(populations):
        storage.start_generation(
            exp, generation, seed=generation, chromosomes=chromosomes, batch_size=5
        )
        evaluate_all(storage, exp, generation, n=12)
        storage.complete_generation(
            exp, generation, GenerationStats.from_fitness(np.arange(12.0)), {}, None
        )
    for order in (range(8), reversed(range(8)), [5, 1, 7, 3]):
        cold = SqlStorage(storage.engine)  # a fresh cache, as another process reads
        for generation in order:
            stored = cold.get_chromosomes(exp, generation)
            assert stored.tobytes() == populations[generation].tobytes()


def test_generation_time_sums_the_complete_generations_and_dates_the_open_one(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = new_experiment(storage).id
    assert storage.generation_time(exp) == GenerationTime(0.0, None)
    storage.set_status(exp, ExperimentStatus.RUNNING)
    for g, wall_s in enumerate([2.5, 1.25]):
        storage.start_generation(exp, g, seed=5, chromosomes=population(10), batch_size=5)
        evaluate_all(storage, exp, g)
        stats = dataclasses.replace(GenerationStats.from_fitness(np.arange(10.0)), wall_s=wall_s)
        storage.complete_generation(exp, g, stats, {}, None)
    clock.advance(3600)  # paused, say: no generation runs, nothing is added
    assert storage.generation_time(exp) == GenerationTime(3.75, None)
    storage.start_generation(exp, 2, seed=5, chromosomes=population(10), batch_size=5)
    assert storage.generation_time(exp) == GenerationTime(3.75, clock.now)
    with pytest.raises(NotFound):
        storage.generation_time("exp-missing")
