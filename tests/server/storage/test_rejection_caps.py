"""What a hostile worker can make the server store is bounded: refused results past the
caps per experiment and per worker name are counted, not stored one row each (SQLite and
Postgres)."""

from __future__ import annotations

from sqlalchemy import func, select

from server.storage import ExperimentStatus, SqlStorage
from server.storage.models import RejectedRow, RejectionOverflowRow
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from tests.server.storage.test_contract import new_experiment, population


def _rows(storage: SqlStorage, table: type, experiment_id: str) -> int:
    with storage._read() as session:
        return int(
            session.scalar(
                select(func.count()).select_from(table).where(table.experiment_id == experiment_id)
            )
            or 0
        )


def test_a_flood_from_one_name_stores_its_cap_of_rows_and_counts_every_refusal(
    storage: SqlStorage,
) -> None:
    storage.rejected_rows_per_worker = 5
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=4)
    storage.record_rejected(exp, 0, 0, f"{VERIFICATION_FAILED}: a lie", worker="m")
    for _ in range(39):
        storage.record_rejected(exp, 0, 0, f"{QUARANTINED_WORKER} 'm'", worker="m")

    assert _rows(storage, RejectedRow, exp) == 5  # the cap, whatever the flood
    assert _rows(storage, RejectionOverflowRow, exp) == 1  # one counter: m, quarantined
    assert storage.count_rejected(exp) == 40
    assert storage.count_rejected_unstored(exp) == 35
    assert storage.count_rejected_by_kind(exp) == {
        "verification": 1,
        "quarantined": 39,
        "invalid": 0,
    }
    assert storage.count_rejected_total(reason_prefix=QUARANTINED_WORKER) == 39
    assert storage.count_rejected_total(reason_prefix=VERIFICATION_FAILED) == 1
    workers, tallies = storage.rejection_tallies(exp)
    assert workers == 1
    assert [(t.worker, t.total) for t in tallies] == [("m", 40)]


def test_fresh_names_past_the_experiments_cap_are_counted_together_in_bounded_rows(
    storage: SqlStorage,
) -> None:
    storage.rejected_rows_per_experiment = 10
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=4)
    for n in range(200):  # a new name for every forgery
        storage.record_rejected(exp, 0, 0, f"{QUARANTINED_WORKER} 'sybil-{n}'", worker=f"s{n}")
    storage.record_rejected(exp, 0, 0, "not JSON")  # nameless, past the cap too

    assert _rows(storage, RejectedRow, exp) == 10
    assert _rows(storage, RejectionOverflowRow, exp) == 2  # every other name: 2 kinds
    assert storage.count_rejected(exp) == 201
    assert storage.count_rejected_unstored(exp) == 191
    workers, tallies = storage.rejection_tallies(exp, limit=3)
    assert workers == 10  # the names stored as rows
    assert (tallies[0].worker, tallies[0].total) == (None, 191)  # the rest, together
    assert dict(tallies[0].by_kind) == {"quarantined": 190, "invalid": 1}
    assert sum(storage.count_rejected_by_kind(exp).values()) == 201
    other = new_experiment(storage).id  # the caps are per experiment
    storage.record_rejected(other, 0, 0, f"{QUARANTINED_WORKER} 'x'", worker="x")
    assert _rows(storage, RejectedRow, other) == 1


def test_the_default_caps_bound_rows_per_experiment_and_name(storage: SqlStorage) -> None:
    assert storage.rejected_rows_per_experiment == 1000
    assert storage.rejected_rows_per_worker == 100


def test_deleting_an_experiment_removes_its_counters_past_the_caps(storage: SqlStorage) -> None:
    storage.rejected_rows_per_worker = 1
    exp = new_experiment(storage).id
    storage.start_generation(exp, 0, seed=5, chromosomes=population(4), batch_size=4)
    for _ in range(3):
        storage.record_rejected(exp, 0, 0, f"{QUARANTINED_WORKER} 'm'", worker="m")
    storage.set_status(exp, ExperimentStatus.CANCELLED)
    removed = storage.delete_experiment(exp)
    assert removed["rejection_overflow"] == 1 and removed["rejected_results"] == 1
