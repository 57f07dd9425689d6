"""Recovery times with the default settings: a worker SIGKILLed mid-job, and a server
SIGKILLed and started again.

    python benchmarks/recovery_time.py [--repeats 3] [--json]

Worker: a worker is killed just after it takes a batch; a second worker is warm. Recovery
time is from the kill to the moment that batch's results are stored by the other worker.
What controls it: the worker's heartbeat (UMEVO_WORKER_HEARTBEAT_S, default 0.5 s; its key
expires three beats after the last), the coordinator's check interval (0.25 s) and the
batch's run time; the deadline (UMEVO_TASK_TIMEOUT_S) is only the backstop. Needs Redis.

Server: `umevo serve` (SQLite, two local processes) is SIGKILLed mid-run, with its pool, and
started again on the same data directory. Resume time is from the new process's start (and
from its first answer on /health) to the first result it stores; the lease it left
(UMEVO_LEASE_TTL_S, default 15 s) is taken over at once, and the batches its pool held are
sent again at once. Target for both: under 2 s.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from redis import Redis  # noqa: E402
from rq.job import Job  # noqa: E402
from rq.registry import StartedJobRegistry  # noqa: E402
from rq.serializers import JSONSerializer  # noqa: E402

from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.messages import EvaluationJob  # noqa: E402
from server.execution.rq_executor import RQExecutor  # noqa: E402
from server.settings import Settings  # noqa: E402
from server.storage import SqlStorage, migrate  # noqa: E402

SPEC = {
    "name": "recovery",
    "seed": 9,
    "ga": {"population_size": 20, "generations": 2},
    "evaluation": {"copies": 3, "steps": 2000},
}


def _worker(redis_url: str, queue: str, name: str) -> subprocess.Popen[bytes]:
    env = os.environ | {"UMEVO_REDIS_URL": redis_url, "UMEVO_QUEUE": queue}
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "worker", "--name", name],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def once(redis_url: str) -> float:
    defaults = Settings()
    config = CoordinatorConfig(batch_size=5, task_timeout_s=defaults.task_timeout_s)
    redis = Redis.from_url(redis_url)
    queue = f"umevo-recovery-{uuid.uuid4().hex[:8]}"
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/recovery.sqlite"
        migrate.upgrade(url)
        storage = SqlStorage.from_url(url)
        experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
        stored: dict[tuple[int, int], float] = {}

        def on_event(name: str, job: EvaluationJob) -> None:
            if name == "stored":
                stored.setdefault((job.generation, job.batch), time.perf_counter())

        doomed = _worker(redis_url, queue, f"{queue}-doomed")
        rescuer = _worker(redis_url, queue, f"{queue}-rescuer")
        time.sleep(4)  # both workers warm up and wait
        executor = RQExecutor(redis_url, queue=queue, results_key=f"umevo:results:{queue}")
        coordinator = Coordinator(storage, executor, config, on_event=on_event)
        thread = threading.Thread(target=coordinator.run_until_done, args=(experiment.id, 300))
        try:
            thread.start()
            registry = StartedJobRegistry(queue, connection=redis)
            job_id = None
            while job_id is None:
                for started in registry.get_job_ids():
                    job = Job.fetch(started, connection=redis, serializer=JSONSerializer)
                    if job.worker_name == f"{queue}-doomed":
                        os.kill(doomed.pid, signal.SIGKILL)
                        killed = time.perf_counter()
                        job_id = started
                        break
                time.sleep(0.0005)
            generation = int(job_id.rsplit("-g", 1)[1].split("-")[0])
            batch = int(job_id.rsplit("-b", 1)[1].split("-")[0])
            thread.join(300)
            recovered = stored[(generation, batch)] - killed
            task = next(
                t
                for t in storage.tasks_for_generation(experiment.id, generation)
                if t.batch == batch
            )
            if task.attempts < 2:
                return once(redis_url)  # the job had finished before the kill landed: again
            return recovered
        finally:
            for proc in (doomed, rescuer):
                if proc is not None and proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
            executor.close()
            redis.delete(f"umevo:results:{queue}")


RESTART_SPEC = {
    "name": "restart",
    "seed": 9,
    "ga": {"population_size": 20, "generations": 500},
    "evaluation": {"copies": 3, "steps": 2000},
}


def _serve(data_dir: Path, port: int) -> subprocess.Popen[bytes]:
    env = {
        k: v for k, v in os.environ.items() if k not in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL")
    }
    env |= {"UMEVO_DATA_DIR": str(data_dir), "UMEVO_API_TOKEN": "bench", "UMEVO_WORKERS": "2"}
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def restart_once() -> dict[str, float]:
    """Seconds from a restarted server's start (and from its first /health answer) to the
    first result it stores, and how much of the dead process's lease was left then."""
    import httpx

    from server.storage import sqlite_url_for

    port = _free_port()
    base = f"http://127.0.0.1:{port}"

    def up() -> bool:
        try:
            return httpx.get(f"{base}/health", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    def wait(condition: Any, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise RuntimeError("umevo serve did not get there in time")
            time.sleep(0.01)

    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        server = _serve(data, port)
        try:
            wait(up)
            created = httpx.post(
                f"{base}/experiments",
                json=RESTART_SPEC,
                headers={"Authorization": "Bearer bench", "Confirm-Compute": "yes"},
                timeout=10,
            )
            experiment_id = created.json()["id"]
            storage = SqlStorage.from_url(sqlite_url_for(data))

            def stored() -> int:
                record = storage.get_experiment(experiment_id)
                try:
                    evaluations = storage.get_generation(
                        experiment_id, record.current_generation
                    ).evaluations
                except Exception:
                    evaluations = 0
                return record.current_generation * 1_000_000 + evaluations

            wait(lambda: storage.get_experiment(experiment_id).current_generation >= 2)
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
            killed_at = stored()
            owner = storage.get_experiment(experiment_id).lease_owner
            lease = storage.get_experiment(experiment_id).lease_expires_at
            started = time.perf_counter()
            server = _serve(data, port)
            # Its coordinator starts before it answers HTTP: the lease changes hands first.
            wait(lambda: storage.get_experiment(experiment_id).lease_owner != owner)
            taken = time.perf_counter()
            wait(up)
            answered = time.perf_counter()
            wait(lambda: stored() > killed_at)
            resumed = time.perf_counter()
            left = (lease - datetime.now(UTC)).total_seconds() if lease is not None else 0.0
            return {
                "from_start_s": resumed - started,
                "from_health_s": resumed - answered,
                "lease_taken_after_start_s": taken - started,
                "old_lease_left_s": max(0.0, left),
            }
        finally:
            if server.poll() is None:
                os.killpg(server.pid, signal.SIGKILL)
                server.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--redis-url", default=os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
    )
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--only", choices=("worker", "server"), help="measure one of the two")
    args = parser.parse_args()
    figures: dict[str, Any] = {"benchmark": "recovery_time"}
    if args.only != "server":
        times = [once(args.redis_url) for _ in range(args.repeats)]
        figures |= {"worker_recovery_s": times, "worker_recovery_s_max": max(times)}
    if args.only != "worker":
        restarts = [restart_once() for _ in range(args.repeats)]
        figures |= {
            "server_resume_from_start_s": [r["from_start_s"] for r in restarts],
            "server_resume_from_health_s": [r["from_health_s"] for r in restarts],
            "server_lease_taken_after_start_s": [r["lease_taken_after_start_s"] for r in restarts],
            "old_lease_left_s": [r["old_lease_left_s"] for r in restarts],
        }
    figures |= {
        "worker_heartbeat_s": Settings().worker_heartbeat_s,
        "task_timeout_s": Settings().task_timeout_s,
        "lease_ttl_s": Settings().lease_ttl_s,
        "check_interval_s": CoordinatorConfig().check_interval_s,
    }
    print(
        json.dumps(figures) if args.json else "\n".join(f"{k:>32}  {v}" for k, v in figures.items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
