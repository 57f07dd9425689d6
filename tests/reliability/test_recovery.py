"""Recovery in seconds, with real processes: a dead worker is seen dead from its lapsed
heartbeat (gone from ``/workers`` and ``umevo_live_workers``, its batch sent again at once,
not at its deadline), and a restarted server takes its own leases back at once. Deadlines
and leases are long here (``LONG_S``) so that only those paths can pass within the bounds,
which, like them, scale with UMEVO_TEST_TIME_FACTOR (`tests.services.deadline_s`)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from server.coordinator import CoordinatorConfig
from server.storage import ExperimentRecord, ExperimentStatus, SqlStorage
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.reliability.conftest import FAULT_SPEC, LONG_S, REDIS_URL, Cluster
from tests.reliability.test_processes import LONGER_SPEC
from tests.services import deadline_s
from tests.serving import free_port, start_serve, stop, wait_until_serving

pytestmark = pytest.mark.redis


def _workers(url: str) -> list[str]:
    return [w["name"] for w in httpx.get(f"{url}/workers", timeout=5).json()["workers"]]


def _live_metric(url: str) -> float:
    for line in httpx.get(f"{url}/metrics", timeout=5).text.splitlines():
        if line.startswith("umevo_live_workers "):
            return float(line.split()[1])
    raise AssertionError("umevo_live_workers is missing from /metrics")


def _wait(condition, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
    limit_s = deadline_s(timeout_s)
    deadline = time.monotonic() + limit_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {limit_s:g} s waiting for {what}"
        time.sleep(0.05)


def test_a_sigkilled_worker_disappears_from_workers_and_live_workers(cluster: Cluster) -> None:
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = cluster.tmp / "serve.log"
    env = {"UMEVO_REDIS_URL": REDIS_URL, "UMEVO_QUEUE": cluster.queue, "UMEVO_API_TOKEN": "t"}
    server = start_serve(cluster.tmp / "data", port, log, env)
    try:
        wait_until_serving(url, server, log)
        cluster.start_worker("doomed")
        name = f"{cluster.queue}-doomed"
        _wait(lambda: name in _workers(url), 60, "the worker in /workers")
        # (Workers of other tests sharing the Redis database may come and go meanwhile.)
        _wait(lambda: _live_metric(url) == len(_workers(url)), 30, "the metric to agree")
        os.kill(cluster.workers["doomed"].pid, signal.SIGKILL)
        # RQ's own registration outlives a dead worker by 8 minutes (420 s + 60 s).
        _wait(lambda: name not in _workers(url), 30, "the dead worker to leave /workers")
        _wait(lambda: _live_metric(url) == len(_workers(url)), 30, "the metric to agree")
    finally:
        stop(server)


def test_a_sigkilled_workers_batch_is_sent_again_at_once_not_at_its_deadline(
    cluster: Cluster,
) -> None:
    cluster.start_worker("doomed", freeze_on_first_job=True)
    cluster.run_coordinator(
        CoordinatorConfig(batch_size=2, task_timeout_s=LONG_S, check_interval_s=0.05)
    )
    held = cluster.wait_frozen("doomed")  # it holds the job, stopped: now kill it
    os.kill(cluster.workers["doomed"].pid, signal.SIGKILL)
    cluster.start_worker("rescuer")
    # Any batch left to its LONG_S deadline would outlast this bound.
    final = cluster.finish(timeout_s=240)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), reference_run(FAULT_SPEC))
    generation = int(held.rsplit("-g", 1)[1].split("-")[0])
    batch = int(held.rsplit("-b", 1)[1].split("-")[0])
    task = next(
        t
        for t in cluster.storage.tasks_for_generation(cluster.experiment.id, generation)
        if t.batch == batch
    )
    assert task.attempts == 2, f"the killed worker's batch went out {task.attempts} times"
    assert task.job_id is not None and task.job_id != held


def _kill_mid_run(
    server: subprocess.Popen[bytes], storage: SqlStorage, experiment_id: str, after_generations: int
) -> ExperimentRecord:
    """SIGKILL the server's process group (the API, its coordinator and its pool at once) once
    ``after_generations`` are stored. Each look is taken with the group stopped (SIGSTOP), so
    the run cannot finish between what the look saw and the kill, however loaded the machine
    (looking over HTTP, a loaded machine's test saw generation 2 only after the last)."""
    deadline = time.monotonic() + deadline_s(60)
    while True:
        os.killpg(server.pid, signal.SIGSTOP)
        record = storage.get_experiment(experiment_id)
        if record.current_generation >= after_generations:
            stop(server, signal.SIGKILL)
            return record
        os.killpg(server.pid, signal.SIGCONT)
        assert time.monotonic() < deadline, f"{after_generations} generations not stored in time"
        time.sleep(0.05)


def test_a_restarted_server_takes_its_own_lease_back_at_once(tmp_path: Path) -> None:
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    auth = {"Authorization": "Bearer restart-token"}
    env = {
        "UMEVO_API_TOKEN": "restart-token",
        "UMEVO_WORKERS": "2",
        "UMEVO_BATCH_SIZE": "2",
        "UMEVO_LEASE_TTL_S": str(LONG_S),
        "UMEVO_TASK_TIMEOUT_S": str(LONG_S),  # the dead pool's batches must not wait either
    }

    server = start_serve(tmp_path / "data", port, tmp_path / "serve-0.log", env)
    try:
        wait_until_serving(url, server, tmp_path / "serve-0.log")
        created = httpx.post(f"{url}/experiments", json=LONGER_SPEC, headers=auth, timeout=10)
        assert created.status_code == 201, created.text
        experiment_id = created.json()["id"]
        storage = SqlStorage.from_url(f"sqlite:///{tmp_path / 'data' / 'umevo.sqlite'}")
        killed = _kill_mid_run(server, storage, experiment_id, after_generations=2)
        assert killed.lease_owner is not None  # the dead process's lease, LONG_S to go
        assert killed.current_generation < LONGER_SPEC["ga"]["generations"]
        server = start_serve(tmp_path / "data", port, tmp_path / "serve-1.log", env)
        wait_until_serving(url, server, tmp_path / "serve-1.log")
        _wait(
            lambda: storage.get_experiment(experiment_id).status == ExperimentStatus.COMPLETED,
            120,
            "the restarted server to finish the run",
        )
    finally:
        stop(server)
    assert_same_run(stored_run(storage, experiment_id), reference_run(LONGER_SPEC))
