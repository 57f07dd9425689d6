"""Real `umevo coordinator` processes killed at random points and restarted, and two running
at once: every run still ends exactly as an undisturbed one."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from server.storage import ExperimentStatus, SqlStorage
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.reliability.conftest import FAULT_SPEC, REDIS_URL, Cluster
from tests.serving import REPO, free_port, start_serve

pytestmark = pytest.mark.redis

LONGER_SPEC = FAULT_SPEC | {"ga": {"population_size": 8, "generations": 12}}
# Three kills must all land mid-run, after at least one generation each and a random pause of
# up to 0.3 s: generations take only tens of milliseconds, so the run needs room for that.
KILLED_GENERATIONS = 40
KILLED_SPEC = FAULT_SPEC | {"ga": {"population_size": 8, "generations": KILLED_GENERATIONS}}


def _coordinator(cluster: Cluster, name: str) -> subprocess.Popen[bytes]:
    env = os.environ | {
        "UMEVO_DATABASE_URL": cluster.storage_url,
        "UMEVO_REDIS_URL": REDIS_URL,
        "UMEVO_QUEUE": cluster.queue,
        "UMEVO_LEASE_TTL_S": "1",
        "UMEVO_TASK_TIMEOUT_S": "2",
        "UMEVO_BATCH_SIZE": "2",
    }
    log = (cluster.tmp / f"{name}.log").open("wb")
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "coordinator"],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def _wait_completed(cluster: Cluster, experiment_id: str, timeout_s: float = 120) -> None:
    cluster.wait_for(
        lambda: cluster.storage.get_experiment(experiment_id).status == ExperimentStatus.COMPLETED,
        timeout_s,
        "the experiment to complete",
        0.1,
    )


def test_coordinator_killed_at_random_points_resumes_to_the_undisturbed_result(cluster):
    experiment = cluster.storage.create_experiment(KILLED_SPEC, KILLED_SPEC["seed"], "killed")
    cluster.start_worker("w1")
    cluster.start_worker("w2")
    rng = random.Random(7)
    progress_at_kills = []
    for attempt in range(3):
        proc = _coordinator(cluster, f"coordinator-{attempt}")
        started = cluster.storage.get_experiment(experiment.id).current_generation
        # Let it make some progress, then kill it at a random moment of its work.
        cluster.wait_for(
            lambda s=started: cluster.storage.get_experiment(experiment.id).current_generation > s,
            60,
            "the coordinator to advance",
            0.02,
        )
        time.sleep(rng.uniform(0.0, 0.3))
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        progress_at_kills.append(cluster.storage.get_experiment(experiment.id).current_generation)
    survivor = _coordinator(cluster, "coordinator-final")
    try:
        _wait_completed(cluster, experiment.id)
    finally:
        os.killpg(survivor.pid, signal.SIGTERM)
        survivor.wait(timeout=30)
    killed_mid_run = all(0 < g < KILLED_GENERATIONS for g in progress_at_kills)
    assert killed_mid_run, progress_at_kills
    stored = stored_run(cluster.storage, experiment.id)
    assert_same_run(stored, reference_run(KILLED_SPEC))
    # exactly one row per generation and individual
    assert [len(f) for _, f in stored] == [8] * KILLED_GENERATIONS


def test_two_coordinators_at_once_and_the_holder_killed(cluster):
    experiment = cluster.storage.create_experiment(LONGER_SPEC, LONGER_SPEC["seed"], "two")
    cluster.start_worker("w1")
    first = _coordinator(cluster, "coordinator-a")
    second = _coordinator(cluster, "coordinator-b")
    try:
        cluster.wait_for(
            lambda: cluster.storage.get_experiment(experiment.id).lease_owner is not None,
            30,
            "a coordinator to take the lease",
            0.05,
        )
        holder = cluster.storage.get_experiment(experiment.id).lease_owner
        logs = {"coordinator-a": first, "coordinator-b": second}
        holding = next(
            proc
            for name, proc in logs.items()
            if f"umevo coordinator {holder} started" in (cluster.tmp / f"{name}.log").read_text()
        )
        # Kill the holder mid-run; only the other, waiting on the lease, can finish the run.
        os.killpg(holding.pid, signal.SIGKILL)
        holding.wait()
        assert cluster.storage.get_experiment(experiment.id).current_generation < 12
        _wait_completed(cluster, experiment.id)
    finally:
        for proc in (first, second):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=30)
    assert_same_run(stored_run(cluster.storage, experiment.id), reference_run(LONGER_SPEC))


def _serve(tmp: Path, port: int, name: str) -> subprocess.Popen[bytes]:
    env = {
        "UMEVO_API_TOKEN": "kill-token",
        "UMEVO_WORKERS": "2",
        "UMEVO_LEASE_TTL_S": "1",
        "UMEVO_BATCH_SIZE": "2",
    }
    return start_serve(tmp / "data", port, tmp / f"{name}.log", env)


def test_killed_server_restarts_and_finishes_the_undisturbed_run(tmp_path):
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    auth = {"Authorization": "Bearer kill-token"}

    def up() -> bool:
        try:
            return httpx.get(f"{base}/health", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    def wait(condition, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.05)

    server = _serve(tmp_path, port, "serve-0")
    try:
        wait(up, 60, "the server to start")
        created = httpx.post(f"{base}/experiments", json=LONGER_SPEC, headers=auth, timeout=10)
        assert created.status_code == 201, created.text
        experiment_id = created.json()["id"]

        def generation() -> int:
            return httpx.get(f"{base}/experiments/{experiment_id}", timeout=5).json()[
                "current_generation"
            ]

        wait(lambda: generation() >= 2, 60, "progress")
        os.killpg(server.pid, signal.SIGKILL)  # the API, its coordinator and its pool at once
        server.wait()
        server = _serve(tmp_path, port, "serve-1")
        wait(up, 60, "the server to restart")
        wait(
            lambda: (
                httpx.get(f"{base}/experiments/{experiment_id}", timeout=5).json()["status"]
                == "completed"
            ),
            120,
            "the run to complete after the restart",
        )
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGTERM)
            server.wait(timeout=30)
    storage = SqlStorage.from_url(f"sqlite:///{tmp_path / 'data' / 'umevo.sqlite'}")
    assert_same_run(stored_run(storage, experiment_id), reference_run(LONGER_SPEC))
