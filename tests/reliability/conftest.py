"""Fault-injection fixtures: a real Redis database of its own, real `umevo worker`
processes, and a coordinator running in a thread with short deadlines."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from redis import Redis
from rq.registry import StartedJobRegistry

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.rq_executor import RQExecutor
from server.storage import ExperimentRecord, SqlStorage, migrate
from tests.e2e.test_determinism import _start_worker, _stop_workers
from tests.services import FAULT_REDIS_URL, FAULT_REDIS_URL_ENV, deadline_s, redis_connection
from tests.serving import REPO

# A Redis database of its own, so FLUSHDB here cannot touch other tests' keys.
REDIS_URL = FAULT_REDIS_URL

#: A task deadline or lease far beyond every bound the tests wait within, so that only the
#: fast recovery paths can pass them (3,600 s: the most UMEVO_LEASE_TTL_S takes).
LONG_S = min(deadline_s(600), 3_600.0)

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

    def start_worker(self, name: str, *, freeze_on_first_job: bool = False) -> int:
        """A real `umevo worker` on the queue; with ``freeze_on_first_job`` it stops itself
        (SIGSTOP) once it holds its first job (`FREEZING_WORKER`): wait with `wait_frozen`."""
        log = self.tmp / f"{name}.log"
        if freeze_on_first_job:
            proc = _start_freezing_worker(self.queue, f"{self.queue}-{name}", log)
        else:
            proc = _start_worker(REDIS_URL, self.queue, f"{self.queue}-{name}", log)
        self.workers[name], self.logs[name] = proc, log
        return int(proc.pid)

    def wait_frozen(self, name: str) -> str:
        """Wait until worker ``name`` (started with ``freeze_on_first_job``) has stopped itself
        inside its first job; return that job's id, which RQ has marked started."""
        proc = self.workers[name]

        def frozen() -> bool:
            if proc.poll() is not None:
                pytest.fail(f"{name} exited ({proc.returncode}): {self.logs[name].read_text()}")
            return _process_state(proc.pid) == "T"

        self.wait_for(frozen, 120, f"{name} to take a job and stop itself", poll_s=0.05)
        job = self.started_job()
        assert job is not None, f"{name} stopped inside a job that is not in the started registry"
        return job

    def started_job(self) -> str | None:
        """A job some worker of the queue is running now (RQ's started registry), if any."""
        registry = StartedJobRegistry(self.queue, connection=self.redis)
        ids = registry.get_job_ids()
        return ids[0] if ids else None

    def wait_for(
        self, condition: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.001
    ) -> None:
        """Poll ``condition`` until it holds; fail after ``deadline_s(timeout_s)``."""
        limit_s = deadline_s(timeout_s)
        deadline = time.monotonic() + limit_s
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {limit_s:g} s waiting for {what}")
            time.sleep(poll_s)

    def run_coordinator(self, config: CoordinatorConfig) -> None:
        executor = RQExecutor(
            REDIS_URL, queue=self.queue, results_key=f"umevo:results:{self.queue}"
        )
        coordinator = Coordinator(self.storage, executor, config)

        def drive() -> None:
            try:
                done = coordinator.run_until_done(self.experiment.id, max_seconds=deadline_s(240))
                self.result.append(done)
            finally:
                executor.close()

        self.thread = threading.Thread(target=drive, daemon=True)
        self.thread.start()

    def finish(self, timeout_s: float = 180.0) -> ExperimentRecord:
        """The experiment's record once the coordinator is done; fail after
        ``deadline_s(timeout_s)``."""
        assert self.thread is not None
        limit_s = deadline_s(timeout_s)
        self.thread.join(limit_s)
        if self.thread.is_alive() or not self.result:
            logs = "\n".join(f"--- {n}\n{p.read_text()[-1500:]}" for n, p in self.logs.items())
            pytest.fail(f"the coordinator did not finish in {limit_s:g} s; worker logs:\n{logs}")
        return self.result[0]


#: A `umevo worker` that stops itself (SIGSTOP) at the start of its first job, after RQ has
#: marked the job started and named the worker in it: a worker caught in the middle of a job
#: whatever the machine's load. (A job of FAULT_SPEC takes milliseconds: caught from outside,
#: by polling the started registry, a loaded machine's test often saw none of them.)
FREEZING_WORKER = """
import os, signal, sys
import worker.jobs
evaluate_batch = worker.jobs.evaluate_batch
def freeze_once(*args, **kwargs):
    worker.jobs.evaluate_batch = evaluate_batch
    os.kill(os.getpid(), signal.SIGSTOP)
    return evaluate_batch(*args, **kwargs)
worker.jobs.evaluate_batch = freeze_once
from server.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def _start_freezing_worker(queue: str, name: str, log: Path) -> subprocess.Popen[bytes]:
    env = os.environ | {"UMEVO_REDIS_URL": REDIS_URL, "UMEVO_QUEUE": queue}
    env.pop("UMEVO_DATABASE_URL", None)  # workers need only Redis
    with log.open("wb") as out:
        return subprocess.Popen(
            [sys.executable, "-c", FREEZING_WORKER, "worker", "--name", name],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def _process_state(pid: int) -> str:
    """The state letter of ``pid`` in /proc (``T``: stopped), ``?`` once it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return "?"
    return stat.rsplit(")", 1)[1].split()[0]


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    redis = redis_connection(REDIS_URL, FAULT_REDIS_URL_ENV, socket_timeout=5)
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
