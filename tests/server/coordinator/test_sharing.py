"""Several coordinators share a study, and each experiment's jobs are sized to its share of
the live workers."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.batch import run_job
from server.execution.messages import EvaluationJob
from server.storage import ExperimentStatus, SqlStorage, migrate, sqlite_url_for
from tests.e2e.support import SPEC
from tests.server.coordinator.support import InProcessExecutor


class Workers(InProcessExecutor):
    """Evaluates each job when it is submitted, reporting ``workers`` live workers."""

    def __init__(self, workers: int) -> None:
        super().__init__()
        self.workers = workers
        self.job_sizes: list[int] = []

    def submit(self, job: EvaluationJob) -> None:
        self.job_sizes.append(len(job.chromosome_array()))
        self.outbox.append(run_job(job.to_json_dict(), "bench:1"))

    def parallelism(self) -> int:
        return self.workers


@pytest.fixture
def storage(tmp_path: Path) -> Iterator[SqlStorage]:
    url = sqlite_url_for(tmp_path)
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    yield storage
    storage.close()


def _study(storage: SqlStorage, n: int) -> list[str]:
    return [
        storage.create_experiment({**SPEC, "seed": seed}, seed, f"run-{seed}").id
        for seed in range(1, n + 1)
    ]


def test_capped_coordinators_share_a_study_evenly_and_finish_it(storage: SqlStorage) -> None:
    ids = _study(storage, 4)
    config = CoordinatorConfig(max_experiments=2)
    first = Coordinator(storage, Workers(2), config, owner="first")
    second = Coordinator(storage, Workers(2), config, owner="second")
    first.step()  # the first one started takes only its cap...
    second.step()  # ...and leaves the rest to the second
    owners = [storage.get_experiment(i).lease_owner for i in ids]
    assert sorted(owners, key=str) == ["first", "first", "second", "second"]
    for _ in range(2000):
        busy = [first.step(), second.step()]
        if not any(busy) and all(
            storage.get_experiment(i).status == ExperimentStatus.COMPLETED for i in ids
        ):
            break
    assert [storage.get_experiment(i).status for i in ids] == [ExperimentStatus.COMPLETED] * 4


def test_an_experiment_gets_jobs_of_its_share_of_the_live_workers(storage: SqlStorage) -> None:
    population = SPEC["ga"]["population_size"]
    ids = _study(storage, 4)
    for experiment_id in ids:
        storage.set_status(experiment_id, ExperimentStatus.RUNNING)
    many = Workers(8)
    coordinator = Coordinator(storage, many, CoordinatorConfig(), owner="one")
    coordinator.step()
    # Four experiments on eight workers: two workers each, so a generation is two jobs.
    assert max(many.job_sizes) == -(-population // 2)

    alone = _study(storage, 1)[0]
    for experiment_id in ids:
        storage.set_status(experiment_id, ExperimentStatus.CANCELLED)
    few = Workers(8)
    Coordinator(storage, few, CoordinatorConfig(), owner="two").step(only=alone)
    assert max(few.job_sizes) == -(-population // 8)  # alone, it gets all eight


@pytest.mark.parametrize(("cap", "sharing"), [(None, 4), (2, 2)])
def test_a_study_just_queued_gets_its_first_jobs_sized_for_every_experiment_taken_up(
    storage: SqlStorage, cap: int | None, sharing: int
) -> None:
    # None of the four runs yet when the coordinator starts: the first generation of the
    # first it takes up is still split for all it is about to take up (up to its cap).
    population = SPEC["ga"]["population_size"]
    _study(storage, 4)
    workers = Workers(8)
    coordinator = Coordinator(storage, workers, CoordinatorConfig(max_experiments=cap), owner="o")
    coordinator.step()
    assert workers.job_sizes
    assert max(workers.job_sizes) == -(-population * sharing // 8)
