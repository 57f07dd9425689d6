"""The determinism contract, end to end: every chromosome and fitness value the service
stores equals an in-process reference run, whatever the executor, process count, batch size
or database, and after a coordinator crash and resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.background import config_from
from server.execution.local import LocalExecutor
from server.execution.rq_executor import RQExecutor
from server.settings import Settings
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import CMA_SPEC, SPEC, assert_same_run, reference_run, stored_run

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=["ga", "cma-es"])
def run_spec(request):
    """The run every test below stores: with the paper's GA, and with CMA-ES."""
    return SPEC if request.param == "ga" else CMA_SPEC


@pytest.fixture(scope="module")
def reference(run_spec):
    return reference_run(run_spec)


def _storage(url: str) -> SqlStorage:
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


@pytest.mark.parametrize(("processes", "batch_size"), [(1, 3), (2, 8), (2, 3)])
def test_local_executor_stores_the_reference_run(
    run_spec, reference, empty_database_url, processes, batch_size
):
    storage = _storage(empty_database_url)
    experiment = storage.create_experiment(run_spec, run_spec["seed"], run_spec["name"])
    with LocalExecutor(processes) as executor:
        coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=batch_size))
        final = coordinator.run_until_done(experiment.id, max_seconds=120)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference)
    assert final.current_generation == run_spec["ga"]["generations"]


def test_resume_after_coordinator_crash_gives_the_reference_run(run_spec, reference, tmp_path):
    storage = _storage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    experiment = storage.create_experiment(run_spec, run_spec["seed"], run_spec["name"])
    config = CoordinatorConfig(batch_size=3, lease_ttl_s=0.3)
    for crash_after in (3, 5, 2):  # steps before each simulated crash
        with LocalExecutor(1) as executor:
            doomed = Coordinator(storage, executor, config, owner=f"doomed-{crash_after}")
            for _ in range(crash_after):
                doomed.step(only=experiment.id)
        # The crashed coordinator never releases its lease: the next one waits for expiry.
        time.sleep(0.35)
    with LocalExecutor(1) as executor:
        survivor = Coordinator(storage, executor, config, owner="survivor")
        final = survivor.run_until_done(experiment.id, max_seconds=120)
    assert final.status == ExperimentStatus.COMPLETED
    stored = stored_run(storage, experiment.id)
    assert_same_run(stored, reference)
    assert [len(f) for _, f in stored] == [run_spec["ga"]["population_size"]] * run_spec["ga"][
        "generations"
    ]


def _start_worker(redis_url: str, queue: str, name: str, log: Path) -> subprocess.Popen[bytes]:
    env = os.environ | {"UMEVO_REDIS_URL": redis_url, "UMEVO_QUEUE": queue}
    env.pop("UMEVO_DATABASE_URL", None)  # workers need only Redis
    with log.open("wb") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "server.cli.main", "worker", "--name", name],
            cwd=REPO_ROOT,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def _stop_workers(procs: list[subprocess.Popen[bytes]], logs: list[Path]) -> None:
    for proc in procs:
        os.killpg(proc.pid, signal.SIGTERM)
    for proc, log in zip(procs, logs, strict=True):
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            pytest.fail(f"worker did not stop on SIGTERM; its log:\n{log.read_text()[-3000:]}")


@pytest.mark.redis
@pytest.mark.parametrize(("workers", "batch_size"), [(1, 8), (2, 3)])
def test_rq_workers_store_the_reference_run(
    run_spec, reference, backend, empty_database_url, redis_url, workers, batch_size, tmp_path
):
    storage = _storage(empty_database_url)
    experiment = storage.create_experiment(run_spec, run_spec["seed"], run_spec["name"])
    queue = f"umevo-test-{uuid.uuid4().hex[:8]}"
    results_key = f"umevo:results:{queue}"
    logs = [tmp_path / f"worker-{k}.log" for k in range(workers)]
    procs = [_start_worker(redis_url, queue, f"{queue}-w{k}", logs[k]) for k in range(workers)]
    try:
        with RQExecutor(redis_url, queue=queue, results_key=results_key) as executor:
            coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=batch_size))
            final = coordinator.run_until_done(experiment.id, max_seconds=180)
            executor.connection.delete(results_key)
    finally:
        _stop_workers(procs, logs)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference)


@pytest.mark.parametrize("batch_size", [1, 3])
def test_verifying_every_batch_of_honest_local_workers_stores_the_reference_run(
    run_spec, reference, tmp_path, batch_size
):
    storage = _storage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    experiment = storage.create_experiment(run_spec, run_spec["seed"], run_spec["name"])
    config = CoordinatorConfig(batch_size=batch_size, verify_results=True, verify_rate=1.0)
    with LocalExecutor(2) as executor:
        final = Coordinator(storage, executor, config).run_until_done(experiment.id, 120)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference)
    assert storage.count_rejected(experiment.id) == 0
    assert storage.quarantined_workers(experiment.id) == ()


@pytest.mark.redis
def test_rq_workers_with_every_batch_verified_store_the_reference_run(
    run_spec, reference, redis_url, tmp_path
):
    """Verification as `umevo serve` runs it for RQ workers (config_from), spot-checking every
    batch: real worker processes, the run bit-identical, nothing rejected."""
    storage = _storage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    experiment = storage.create_experiment(run_spec, run_spec["seed"], run_spec["name"])
    queue = f"umevo-test-{uuid.uuid4().hex[:8]}"
    results_key = f"umevo:results:{queue}"
    settings = Settings(redis_url=redis_url, queue=queue, batch_size=3, verify_rate=1.0)
    config = config_from(settings)
    assert config.verify_results
    logs = [tmp_path / f"worker-{k}.log" for k in range(2)]
    procs = [_start_worker(redis_url, queue, f"{queue}-w{k}", logs[k]) for k in range(2)]
    try:
        with RQExecutor(redis_url, queue=queue, results_key=results_key) as executor:
            final = Coordinator(storage, executor, config).run_until_done(experiment.id, 180)
            executor.connection.delete(results_key)
    finally:
        _stop_workers(procs, logs)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference)
    assert storage.count_rejected(experiment.id) == 0
    assert storage.quarantined_workers(experiment.id) == ()


def test_pause_and_resume_give_the_reference_run_and_cancel_stops(run_spec, reference, tmp_path):
    storage = _storage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    paused = storage.create_experiment(run_spec, run_spec["seed"], "paused")
    cancelled = storage.create_experiment(run_spec, run_spec["seed"], "cancelled")
    with LocalExecutor(1) as executor:
        coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=3))
        for _ in range(4):
            coordinator.step()
        storage.set_status(paused.id, ExperimentStatus.PAUSED)
        storage.set_status(cancelled.id, ExperimentStatus.CANCELLED)
        at_cancel = storage.get_experiment(cancelled.id).current_generation
        for _ in range(20):
            coordinator.step()  # neither may advance now
        assert storage.get_experiment(paused.id).status == ExperimentStatus.PAUSED
        assert storage.get_experiment(cancelled.id).current_generation == at_cancel
        storage.set_status(paused.id, ExperimentStatus.RUNNING)
        final = coordinator.run_until_done(paused.id, max_seconds=120)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, paused.id), reference)
    assert storage.get_experiment(cancelled.id).status == ExperimentStatus.CANCELLED
    assert at_cancel < run_spec["ga"]["generations"]


def test_the_search_options_reach_the_coordinator(empty_database_url):
    """Gene ranges, Gaussian steps, encodings and seeding are applied by the service exactly
    as by the in-process reference (both ask through core.evolution.ask_spec)."""
    spec = {
        **SPEC,
        "organiser": {"rate_encoding": "log", "variable_scaling": "normalised"},
        "ga": {
            **SPEC["ga"],
            "mutation": "gaussian",
            "mutation_sigma": 0.5,
            "abstract_init_range": 2.0,
            "initial_chromosomes": [[0.25] * 282],
        },
    }
    reference = reference_run(spec)
    assert reference[0][0][0].tolist() == [0.25] * 282
    storage = _storage(empty_database_url)
    experiment = storage.create_experiment(spec, spec["seed"], spec["name"])
    with LocalExecutor(1) as executor:
        coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=3))
        final = coordinator.run_until_done(experiment.id, max_seconds=120)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference)
