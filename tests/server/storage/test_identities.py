"""The storage of worker identities, provenance and rollbacks, on SQLite and Postgres."""

from __future__ import annotations

import numpy as np
import pytest

from server.storage import BestSoFar, Conflict, EvaluationRecord, GenerationStats, NotFound
from server.storage.sql import SqlStorage

SPEC = {"name": "ids", "ga": {"population_size": 4}}


def _generation(storage: SqlStorage, experiment_id: str, g: int) -> None:
    storage.start_generation(experiment_id, g, 7 + g, np.full((4, 3), float(g)), batch_size=2)
    records = [
        EvaluationRecord(index=i, fitness=float(g + i), copy_fitness=np.array([float(g + i)]))
        for i in range(4)
    ]
    storage.record_results(experiment_id, g, records, worker="alice")
    storage.complete_generation(
        experiment_id,
        g,
        GenerationStats.from_fitness(np.arange(4.0) + g, wall_s=0.1),
        ga_state={"generation": g + 1},
        best=BestSoFar(float(g + 3), g, 3),
    )


def test_identities_are_issued_once_per_name_revoked_and_quarantined(storage: SqlStorage) -> None:
    alice = storage.add_worker_identity("wt-a", "alice", "s1", "k1")
    storage.add_worker_identity("wt-m", "mallory", "s2", "k2")
    assert (alice.name, alice.state, alice.verified_batches) == ("alice", "active", 0)
    with pytest.raises(Conflict, match="'alice' exists already"):
        storage.add_worker_identity("wt-b", "alice", "s3", "k3")
    for _ in range(9):
        storage.record_verified_batch("wt-a")
    assert storage.quarantine_identity("wt-m", "verification failed: a lie", trust_cap=4)
    assert not storage.quarantine_identity("wt-m", "again", trust_cap=4)  # the first stays
    by_name = {i.name: i for i in storage.worker_identities()}
    assert by_name["alice"].verified_batches == 4  # capped after the mismatch
    assert by_name["mallory"].state == "quarantined"
    assert by_name["mallory"].quarantine_reason == "verification failed: a lie"
    assert storage.revoke_worker_identity("alice").state == "revoked"
    with pytest.raises(NotFound):
        storage.revoke_worker_identity("nobody")


def test_a_rollback_deletes_the_generations_from_the_tainted_one_and_keeps_the_history(
    storage: SqlStorage,
) -> None:
    experiment = storage.create_experiment(SPEC, 1, "ids")
    storage.add_worker_identity("wt-m", "mallory", "s", "k")
    for g in range(3):
        _generation(storage, experiment.id, g)
    storage.record_provenance(experiment.id, 2, [(1, "wt-m", 2), (0, "wt-m", 1)])
    storage.record_provenance(experiment.id, 1, [(0, "wt-m", 1)])
    storage.record_provenance(experiment.id, 1, [(0, "wt-m", 1)])  # kept once
    storage.record_rejected(experiment.id, 2, 0, "verification failed: x", worker="mallory")
    assert storage.tainted_generation(experiment.id) is None  # not caught yet
    storage.quarantine_identity("wt-m", "verification failed: x", trust_cap=4)
    taint = storage.tainted_generation(experiment.id)
    assert taint is not None and (taint.generation, taint.identity) == (1, "mallory")

    rollback = storage.roll_back(
        experiment.id, 1, {"generation": 1}, BestSoFar(3.0, 0, 3), "mallory", "caught"
    )

    assert (rollback.epoch, rollback.from_generation, rollback.reached_generation) == (1, 1, 3)
    after = storage.get_experiment(experiment.id)
    assert (after.current_generation, after.best_fitness, after.best_generation) == (1, 3.0, 0)
    assert after.ga_state == {"generation": 1}
    assert [g.generation for g in storage.generation_history(experiment.id)] == [0]
    with pytest.raises(NotFound):
        storage.get_fitness(experiment.id, 1)
    assert storage.tainted_generation(experiment.id) is None  # its provenance went too
    assert storage.count_rejected(experiment.id) == 1  # refusals stay on record
    assert storage.rollback_epoch(experiment.id) == 1
    assert [r.epoch for r in storage.rollbacks(experiment.id)] == [1]
    _generation(storage, experiment.id, 1)  # computed again from there
    assert storage.get_fitness(experiment.id, 1).tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(Conflict):
        storage.roll_back(experiment.id, 5, {}, None, "mallory", "past the end")


def test_a_generation_coded_against_chromosomes_another_process_replaced_is_coded_again(
    database_url: str,
) -> None:
    # This instance codes generation 2 against generation 1 as it stored it, without a
    # read; another process rolled generation 1 back and stored different chromosomes.
    here, there = SqlStorage.from_url(database_url), SqlStorage.from_url(database_url)
    try:
        experiment = here.create_experiment(SPEC, 1, "ids")
        for g in range(2):
            _generation(here, experiment.id, g)
        there.roll_back(experiment.id, 1, {"generation": 1}, None, "mallory", "caught")
        replaced = np.arange(12.0).reshape(4, 3)
        there.start_generation(experiment.id, 1, 8, replaced, batch_size=2)
        records = [EvaluationRecord(index=i, fitness=1.0) for i in range(4)]
        there.record_results(experiment.id, 1, records, worker="alice")
        stats = GenerationStats.from_fitness(np.ones(4), wall_s=0.1)
        there.complete_generation(experiment.id, 1, stats, {"generation": 2}, None)
        upcoming = np.vstack([replaced[:2], np.full((2, 3), 5.0)])

        here.start_generation(experiment.id, 2, 9, upcoming, batch_size=2)

        fresh = SqlStorage.from_url(database_url)
        np.testing.assert_array_equal(fresh.get_chromosomes(experiment.id, 2), upcoming)
        np.testing.assert_array_equal(fresh.get_chromosomes(experiment.id, 1), replaced)
        fresh.close()
    finally:
        here.close()
        there.close()
