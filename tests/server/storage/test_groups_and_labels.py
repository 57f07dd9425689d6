"""The storage contract for groups (sweeps), labels and deletion, on SQLite and Postgres."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from sqlalchemy import func, select

from server.storage import (
    BestSoFar,
    Conflict,
    EvaluationRecord,
    ExperimentStatus,
    GenerationStats,
    InvalidArgument,
    MemberInput,
    NotFound,
    SqlStorage,
)
from server.storage.models import Base
from server.storage.sql.groups import member_ids
from server.storage.sql.labels import experiment_tables


def _members(n: int) -> list[MemberInput]:
    return [
        MemberInput(spec={"name": f"m{k}", "k": k}, seed=k, name=f"m{k}", configuration={"ga.x": k})
        for k in range(n)
    ]


@contextmanager
def _rows_capped(storage: SqlStorage, *, per_worker: int) -> Iterator[None]:
    default = storage.rejected_rows_per_worker
    storage.rejected_rows_per_worker = per_worker
    try:
        yield
    finally:
        storage.rejected_rows_per_worker = default


def _fill(storage: SqlStorage, experiment_id: str) -> None:
    """Rows of the experiment in every table a run and its labels write."""
    storage.start_generation(experiment_id, 0, 7, np.ones((4, 3)), batch_size=2)
    storage.record_rejected(experiment_id, 0, 0, "bad shape", worker="w")
    with _rows_capped(storage, per_worker=1):  # past the cap: a counter (rejection_overflow)
        storage.record_rejected(experiment_id, 0, 0, "bad shape", worker="w")
    storage.quarantine_worker(experiment_id, "w", 0, 0, "verification failed")
    results = [EvaluationRecord(index=i, fitness=float(i)) for i in range(4)]
    storage.record_results(experiment_id, 0, results, worker="w")
    storage.complete_generation(
        experiment_id,
        0,
        GenerationStats.from_fitness(np.arange(4.0)),
        ga_state={},
        best=BestSoFar(fitness=3.0, generation=0, index=3),
    )
    identity = f"id-{experiment_id}"
    storage.add_worker_identity(identity, f"worker-{experiment_id}", "secret", "key")
    storage.record_provenance(experiment_id, 0, [(0, identity, 1)])
    storage.roll_back(experiment_id, 1, {}, None, identity=f"worker-{experiment_id}", reason="x")
    storage.update_labels(experiment_id, add_tags=["a", "b"], note="n", archived=True)


def _rows_of(storage: SqlStorage, experiment_id: str) -> dict[str, int]:
    with storage.engine.connect() as connection:
        out = {}
        for table in experiment_tables():
            key = table.c.id if table.name == "experiments" else table.c.experiment_id
            out[table.name] = connection.scalar(
                select(func.count()).select_from(table).where(key == experiment_id)
            )
        return out


def test_a_group_and_all_its_experiments_are_created_together(storage: SqlStorage) -> None:
    group = storage.create_group("sweep", {"grid": {"ga.x": [0, 1, 2]}}, _members(3), "ann")

    assert group.id.startswith("swp-") and group.owner == "ann"
    assert [m.configuration for m in group.members] == [{"ga.x": k} for k in range(3)]
    for member in group.members:
        experiment = storage.get_experiment(member.experiment_id)
        assert experiment.status == ExperimentStatus.QUEUED and experiment.owner == "ann"
        assert experiment.seed == member.seed
    listed = storage.list_experiments(group_id=group.id)
    assert listed.total == 3
    assert storage.get_group(group.id) == group
    assert storage.list_groups().items == (group,)


def test_a_group_that_cannot_be_stored_whole_stores_nothing(storage: SqlStorage) -> None:
    members = [*_members(2), MemberInput(spec={}, seed=-1, name="bad", configuration={})]
    with pytest.raises(InvalidArgument):
        storage.create_group("sweep", {}, members)
    # the third member's id is taken: neither the group nor its first two are stored
    storage.create_experiment({"s": 1}, 1, "squatter", experiment_id=member_ids("swp-k", 3)[2])
    with pytest.raises(Conflict, match="nothing of the group was stored"):
        storage.create_group("sweep", {}, _members(3), group_id="swp-k")
    assert storage.list_experiments().total == 1
    assert storage.list_groups().total == 0


def test_a_retried_group_with_its_key_returns_the_same_experiments(storage: SqlStorage) -> None:
    first = storage.create_group("sweep", {"a": 1}, _members(2), "ann", group_id="swp-k1")
    again = storage.create_group("sweep", {"a": 1}, _members(2), "ann", group_id="swp-k1")
    assert again == first
    assert storage.list_experiments().total == 2
    with pytest.raises(Conflict, match="different sweep"):
        storage.create_group("sweep", {"a": 2}, _members(2), "ann", group_id="swp-k1")


def test_labels_are_added_removed_and_filtered_on(storage: SqlStorage) -> None:
    one = storage.create_experiment({"s": 1}, 1, "one").id
    two = storage.create_experiment({"s": 2}, 2, "two").id

    labels = storage.update_labels(one, add_tags=["b", "a", "a"], note="first try")
    assert labels.tags == ("a", "b") and labels.note == "first try" and not labels.archived
    labels = storage.update_labels(one, remove_tags=["b"], archived=True)
    assert labels.tags == ("a",) and labels.note == "first try" and labels.archived
    archived_at = labels.archived_at
    assert storage.update_labels(one, archived=True).archived_at == archived_at  # kept
    assert storage.update_labels(one, note="").note is None  # "" clears it

    assert [e.id for e in storage.list_experiments(archived=False).items] == [two]
    assert [e.id for e in storage.list_experiments(archived=True).items] == [one]
    assert storage.list_experiments().total == 2  # None: both
    assert [e.id for e in storage.list_experiments(tag="a").items] == [one]
    assert storage.labels([one, two, "exp-none"])["exp-none"].tags == ()
    assert not storage.update_labels(one, archived=False).archived
    assert storage.list_experiments(archived=False).total == 2


def test_bad_labels_are_refused_and_change_nothing(storage: SqlStorage) -> None:
    experiment = storage.create_experiment({"s": 1}, 1, "one").id
    with pytest.raises(InvalidArgument, match="'has space' is not a tag"):
        storage.update_labels(experiment, add_tags=["ok", "has space"])
    with pytest.raises(InvalidArgument, match="the limit is 32"):
        storage.update_labels(experiment, add_tags=[f"t{k}" for k in range(33)])
    with pytest.raises(NotFound):
        storage.update_labels("exp-missing", add_tags=["x"])
    assert storage.labels([experiment])[experiment].tags == ()


def test_deleting_an_experiment_removes_its_rows_from_every_table(storage: SqlStorage) -> None:
    group = storage.create_group("sweep", {}, _members(2))
    doomed, kept = (m.experiment_id for m in group.members)
    for experiment_id in (doomed, kept):
        _fill(storage, experiment_id)
        storage.set_status(experiment_id, ExperimentStatus.CANCELLED)
    before = _rows_of(storage, kept)
    # every table of the models that holds experiments' rows is covered
    holding = {t.name for t in Base.metadata.sorted_tables if "experiment_id" in t.c}
    assert holding | {"experiments"} == set(before)
    assert all(before[name] > 0 for name in before)

    removed = storage.delete_experiment(doomed)

    assert removed == before  # the same rows as the twin had, table by table
    assert set(_rows_of(storage, doomed).values()) == {0}
    assert _rows_of(storage, kept) == before
    assert [m.experiment_id for m in storage.get_group(group.id).members] == [kept]
    with pytest.raises(NotFound):
        storage.get_experiment(doomed)
    with pytest.raises(NotFound):
        storage.delete_experiment(doomed)

    storage.delete_experiment(kept)  # the last member takes its group with it
    with pytest.raises(NotFound):
        storage.get_group(group.id)


def test_an_experiment_that_is_not_final_cannot_be_deleted(storage: SqlStorage) -> None:
    experiment = storage.create_experiment({"s": 1}, 1, "one").id
    _fill(storage, experiment)
    storage.set_status(experiment, ExperimentStatus.RUNNING)
    with pytest.raises(Conflict, match=r"is running.*cancel it first"):
        storage.delete_experiment(experiment)
    assert storage.get_generation(experiment, 0).size == 4
