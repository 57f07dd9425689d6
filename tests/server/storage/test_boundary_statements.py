"""The generation boundary's transaction reads the generation it completes once and writes
it once: the results stored with it set their `evaluated` bits in the completion's update."""

from __future__ import annotations

from datetime import timedelta

import numpy as np
from sqlalchemy import event

from server.storage import (
    Dispatch,
    EvaluationRecord,
    ExperimentStatus,
    GenerationStats,
    GenerationStatus,
    NextGeneration,
    SqlStorage,
    TaskKey,
)
from tests.server.storage.conftest import FakeClock


def _results(indices: range) -> list[EvaluationRecord]:
    return [EvaluationRecord(index=i, fitness=float(i)) for i in indices]


def test_the_boundary_reads_and_writes_the_generation_it_completes_once(
    storage: SqlStorage, clock: FakeClock
) -> None:
    exp = storage.create_experiment({"name": "boundary"}, seed=1, name="boundary").id
    storage.set_status(exp, ExperimentStatus.RUNNING)
    chromosomes = np.random.default_rng(0).normal(size=(10, 3))
    storage.start_generation(exp, 0, seed=5, chromosomes=chromosomes, batch_size=4)
    dispatches = tuple(
        Dispatch(TaskKey(exp, 1, b), f"job-1-{b}", clock.now + timedelta(seconds=10))
        for b in range(3)
    )
    statements: list[str] = []

    def note(_conn: object, _cursor: object, statement: str, *_args: object) -> None:
        statements.append(" ".join(statement.split()))

    event.listen(storage.engine, "before_cursor_execute", note)
    try:
        started = storage.complete_and_start_generation(
            exp,
            0,
            GenerationStats.from_fitness(np.arange(10.0)),
            {},
            None,
            NextGeneration(7, chromosomes[::-1], 4, dispatches),
            last_results=_results(range(8, 10)),
            worker="last",
            earlier_results=[(_results(range(8)), "first")],
        )
    finally:
        event.remove(storage.engine, "before_cursor_execute", note)

    assert started is not None and started.generation == 1
    reads = [s for s in statements if s.startswith("SELECT") and "FROM generations" in s]
    updates = [s for s in statements if s.startswith("UPDATE generations")]
    # The one it completes, locked; whether the next exists is not read: none can exist beyond
    # the experiment's current generation, and that is the one it completes.
    assert len(reads) == 1, reads
    assert len(updates) == 1, updates  # its completion, with the results' bits
    done = storage.get_generation(exp, 0)
    assert done.status == GenerationStatus.COMPLETE and done.evaluations == 10
    np.testing.assert_array_equal(storage.get_fitness(exp, 0), np.arange(10.0))
    # The bits were written: every individual counts as stored, none is stored twice.
    assert storage.record_results(exp, 0, _results(range(10)), worker="late") == 0
