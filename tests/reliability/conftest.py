"""Fault-injection fixtures: a real Redis database of its own, real `umevo worker`
processes, and a coordinator running in a thread with short deadlines."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from redis import Redis
from redis.exceptions import RedisError
from rq.registry import StartedJobRegistry

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.rq_executor import RQExecutor
from server.storage import ExperimentRecord, SqlStorage, migrate
from tests.e2e.test_determinism import _start_worker, _stop_workers
from tests.services import service_missing

# A Redis database of its own, so FLUSHDB here cannot touch other tests' keys.
REDIS_URL = os.environ.get("UMEVO_TEST_FAULT_REDIS_URL", "redis://127.0.0.1:6379/7")

FAULT_SPEC: dict[str, Any] = {
    "name": "faults",
    "seed": 5,
    "ga": {"population_size": 8, "generations": 3},
    "evaluation": {"copies": 2, "steps": 1500, "battery_life_s": 1e6},
}


@dataclass
class Cluster:
    """Workers, a coordinator thread and the storage of one experiment."""

    tmp: Path
    storage_url: str
    redis: Redis
    queue: str
    storage: SqlStorage
    experiment: ExperimentRecord
    workers: dict[str, Any] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)
    result: list[ExperimentRecord] = field(default_factory=list)
    thread: threading.Thread | None = None

    def start_worker(self, name: str) -> int:
        log = self.tmp / f"{name}.log"
        proc = _start_worker(REDIS_URL, self.queue, f"{self.queue}-{name}", log)
        self.workers[name], self.logs[name] = proc, log
        return int(proc.pid)

    def started_job(self) -> str | None:
        """A job some worker of the queue is running now (RQ's started registry), if any."""
        registry = StartedJobRegistry(self.queue, connection=self.redis)
        ids = registry.get_job_ids()
        return ids[0] if ids else None

    def wait_for(
        self, condition: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.001
    ) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
            time.sleep(poll_s)

    def run_coordinator(self, config: CoordinatorConfig) -> None:
        executor = RQExecutor(
            REDIS_URL, queue=self.queue, results_key=f"umevo:results:{self.queue}"
        )
        coordinator = Coordinator(self.storage, executor, config)

        def drive() -> None:
            try:
                self.result.append(coordinator.run_until_done(self.experiment.id, max_seconds=180))
            finally:
                executor.close()

        self.thread = threading.Thread(target=drive, daemon=True)
        self.thread.start()

    def finish(self, timeout_s: float = 180.0) -> ExperimentRecord:
        assert self.thread is not None
        self.thread.join(timeout_s)
        if self.thread.is_alive() or not self.result:
            logs = "\n".join(f"--- {n}\n{p.read_text()[-1500:]}" for n, p in self.logs.items())
            pytest.fail(f"the coordinator did not finish in {timeout_s} s; worker logs:\n{logs}")
        return self.result[0]


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    redis = Redis.from_url(REDIS_URL, socket_timeout=5)
    try:
        redis.ping()
    except RedisError as exc:
        service_missing(f"Redis is not reachable at {REDIS_URL} ({exc}); start it")
    url = f"sqlite:///{tmp_path / 'faults.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(FAULT_SPEC, FAULT_SPEC["seed"], FAULT_SPEC["name"])
    queue = f"umevo-fault-{uuid.uuid4().hex[:8]}"
    c = Cluster(
        tmp=tmp_path,
        storage_url=url,
        redis=redis,
        queue=queue,
        storage=storage,
        experiment=experiment,
    )
    try:
        yield c
    finally:
        for proc in c.workers.values():
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGCONT)  # so that a stopped worker can shut down
        alive = [n for n, p in c.workers.items() if p.poll() is None]
        _stop_workers([c.workers[n] for n in alive], [c.logs[n] for n in alive])
        redis.flushdb()


from tests.e2e.conftest import empty_database_url_postgres  # noqa: E402, F401
from tests.server.storage.conftest import postgres_admin  # noqa: E402, F401
