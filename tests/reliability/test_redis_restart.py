"""Redis restarted with no persistence in the middle of a run: the workers reconnect, the
coordinator re-dispatches what Redis forgot from the database, and the run ends exactly as an
undisturbed one. Uses a private redis-server on a free port, so the shared one is untouched."""

from __future__ import annotations

import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from redis import Redis
from redis.exceptions import RedisError

from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.background import run_loop
from server.execution.rq_executor import RQExecutor
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.e2e.test_determinism import _start_worker, _stop_workers
from tests.reliability.conftest import FAULT_SPEC
from tests.services import tool_missing

pytestmark = pytest.mark.redis
SPEC = FAULT_SPEC | {"ga": {"population_size": 8, "generations": 8}}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class PrivateRedis:
    def __init__(self, tmp: Path) -> None:
        self.port = _free_port()
        self.tmp = tmp
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [
                "redis-server",
                "--port",
                str(self.port),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
                "--appendonly",
                "no",
                "--dir",
                str(self.tmp),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while True:
            try:
                Redis.from_url(self.url, socket_timeout=1).ping()
                return
            except RedisError:
                if time.monotonic() > deadline:
                    pytest.fail(f"redis-server did not start on port {self.port}")
                time.sleep(0.05)

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.kill()
        self.proc.wait()


@pytest.fixture
def private_redis(tmp_path: Path) -> Iterator[PrivateRedis]:
    if shutil.which("redis-server") is None:
        tool_missing("redis-server", "redis-server", "Redis cannot be restarted by the test")
    server = PrivateRedis(tmp_path)
    server.start()
    yield server
    if server.proc is not None and server.proc.poll() is None:
        server.kill()


def test_redis_restarted_without_persistence_mid_run_loses_nothing(private_redis, tmp_path):
    url = f"sqlite:///{tmp_path / 'restart.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    queue = "umevo-restart"
    logs = [tmp_path / f"worker-{k}.log" for k in range(2)]
    workers = [_start_worker(private_redis.url, queue, f"restart-w{k}", logs[k]) for k in range(2)]
    executor = RQExecutor(private_redis.url, queue=queue, results_key=f"umevo:results:{queue}")
    coordinator = Coordinator(
        storage,
        executor,
        CoordinatorConfig(batch_size=2, task_timeout_s=1.5, check_interval_s=0.05),
    )
    stop = threading.Event()
    thread = threading.Thread(target=run_loop, args=(coordinator, stop), daemon=True)
    thread.start()

    def generation() -> int:
        return storage.get_experiment(experiment.id).current_generation

    try:
        deadline = time.monotonic() + 60
        while generation() < 2:
            assert time.monotonic() < deadline, "the run did not start"
            time.sleep(0.02)
        private_redis.kill()  # everything Redis held is gone: queue, jobs, results
        at_restart = generation()
        time.sleep(1.0)
        private_redis.start()
        deadline = time.monotonic() + 120
        while storage.get_experiment(experiment.id).status != ExperimentStatus.COMPLETED:
            if time.monotonic() > deadline:
                text = "\n".join(log.read_text()[-1500:] for log in logs)
                pytest.fail(f"the run did not finish after the restart; worker logs:\n{text}")
            time.sleep(0.05)
    finally:
        stop.set()
        thread.join(30)
        executor.close()
        _stop_workers(workers, logs)
    assert 2 <= at_restart < SPEC["ga"]["generations"]
    assert_same_run(stored_run(storage, experiment.id), reference_run(SPEC))
