"""`ResultBatch`: a batch's results as arrays are stored exactly as the same results handed
over one `EvaluationRecord` each (the form any storage reads), on every backend."""

from __future__ import annotations

import numpy as np
import pytest

from server.storage import ResultBatch, SqlStorage
from server.storage.sql.individuals import result_params

REASONS = ("running", "collision", "collision_moving", "battery")
BEHAVIOURS = ("seek_light", "avoid_obstacles", "explore", "charge")  # not in sorted order


def _batch(first_index: int = 3, rows: int = 6, seed: int = 0) -> ResultBatch:
    rng = np.random.default_rng(seed)
    copies = rng.random((rows, 5)) * 10
    copies[0, 0] = 0.0
    copies[1, 1] = 1e-300  # tiny and long reprs round-trip too
    shares = rng.dirichlet(np.ones(len(BEHAVIOURS)), size=rows)
    shares[2] = [1.0, 0.0, 0.0, 0.0]
    return ResultBatch(
        first_index=first_index,
        fitness=copies.sum(axis=1),
        copy_fitness=copies,
        termination=rng.integers(0, len(REASONS), size=(rows, 5)).astype(np.uint8),
        termination_step=rng.integers(-1, 2000, size=(rows, 5)).astype(np.int32),
        behaviour_share=shares,
        reasons=REASONS,
        behaviours=BEHAVIOURS,
    )


def test_a_result_batch_is_encoded_exactly_as_its_records_one_at_a_time() -> None:
    batch = _batch()
    fast = result_params(batch, "host:1")
    one_by_one = result_params(list(batch), "host:1")
    assert fast == one_by_one  # the canonical JSON texts and the copy bytes, equal
    assert [r.index for r in fast] == list(range(3, 9))


def test_a_result_batch_reads_as_the_records_it_stands_for() -> None:
    batch = _batch(rows=3)
    record = batch[1]
    assert record.index == 4
    assert record.fitness == float(batch.fitness[1])
    assert record.termination == {
        "reason": [REASONS[c] for c in batch.termination[1].tolist()],
        "step": batch.termination_step[1].tolist(),
    }
    assert record.behaviour_share == dict(
        zip(BEHAVIOURS, batch.behaviour_share[1].tolist(), strict=True)
    )
    assert [r.index for r in batch[-2:]] == [4, 5]
    with pytest.raises(IndexError):
        batch[3]


def test_a_result_batch_stores_what_its_records_store(storage: SqlStorage) -> None:
    spec = {"name": "batch"}
    rows = np.random.default_rng(1).random((12, 4))
    stored = {}
    for name, as_records in (("arrays", False), ("records", True)):
        experiment = storage.create_experiment(spec, 1, name)
        storage.start_generation(experiment.id, 0, 5, rows, 6)
        batch = _batch(first_index=6, rows=6)
        given = list(batch) if as_records else batch
        assert storage.record_results(experiment.id, 0, given, "host:1") == 6
        assert storage.record_results(experiment.id, 0, batch, "host:2") == 0  # stored once
        stored[name] = [
            (
                i.index,
                i.fitness,
                None if i.copy_fitness is None else i.copy_fitness.tobytes(),
                i.termination,
                i.behaviour_share,
                i.worker,
            )
            for i in storage.get_individuals(experiment.id, 0)
        ]
    assert stored["arrays"] == stored["records"]
    assert stored["arrays"][6][5] == "host:1"
