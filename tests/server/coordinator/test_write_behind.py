"""Results held back for the generation boundary (`CoordinatorConfig.write_behind_s`): written
within their time even if the generation never completes, never lost to a look, and a
coordinator killed while it holds some leaves a run that resumes to the same results."""

from __future__ import annotations

import time
from typing import Any

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.batch import run_job
from server.execution.messages import EvaluationJob
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import SPEC, assert_same_run, reference_run, stored_run
from tests.server.coordinator.support import InProcessExecutor


def _storage(tmp_path: Any) -> SqlStorage:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


class FirstBatchOnly(InProcessExecutor):
    """Answers batch 0 of each generation; the other batches' workers never answer."""

    def submit(self, job: EvaluationJob) -> None:
        if job.batch == 0:
            self.outbox.append(run_job(job.to_json_dict(), "test:1"))


class Everything(InProcessExecutor):
    def submit(self, job: EvaluationJob) -> None:
        self.outbox.append(run_job(job.to_json_dict(), "test:1"))


def test_a_held_result_is_written_once_its_time_is_up_though_its_generation_waits(
    tmp_path: Any,
) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(
        batch_size=4, check_interval_s=3600, lease_ttl_s=3600, write_behind_s=0.2
    )
    coordinator = Coordinator(storage, FirstBatchOnly(), config)
    assert coordinator.step(only=experiment.id)
    assert storage.get_generation(experiment.id, 0).evaluations == 0  # held
    started = time.monotonic()
    while storage.get_generation(experiment.id, 0).evaluations == 0:
        assert time.monotonic() - started < 60, "the held result was never written"
        coordinator.step(only=experiment.id)
    assert time.monotonic() - started >= 0.15  # not before its time
    assert storage.get_generation(experiment.id, 0).evaluations == 4
    coordinator.release_all()


def test_releasing_an_experiment_writes_what_it_holds(tmp_path: Any) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(batch_size=4, check_interval_s=3600, write_behind_s=3600)
    coordinator = Coordinator(storage, FirstBatchOnly(), config)
    assert coordinator.step(only=experiment.id)
    assert storage.get_generation(experiment.id, 0).evaluations == 0
    coordinator.release_all()
    assert storage.get_generation(experiment.id, 0).evaluations == 4


def test_a_coordinator_killed_while_it_holds_results_leaves_a_run_that_resumes_bit_identical(
    tmp_path: Any,
) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    killed = Coordinator(
        storage,
        FirstBatchOnly(),
        CoordinatorConfig(batch_size=4, lease_ttl_s=0.5, task_timeout_s=0.5, write_behind_s=3600),
    )
    assert killed.step(only=experiment.id)  # batch 0's result held, batch 1's never comes
    assert storage.get_generation(experiment.id, 0).evaluations == 0
    del killed  # as kill -9: nothing written, the lease left to expire

    time.sleep(0.6)  # the lease and the batches' deadlines pass
    successor = Coordinator(storage, Everything(), CoordinatorConfig(batch_size=4))
    final = successor.run_until_done(experiment.id, 120)
    successor.release_all()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference_run())
