"""Recovery time after a worker is SIGKILLed mid-job, with the default settings.

    python benchmarks/recovery_time.py [--repeats 3] [--json]

A worker is killed just after it takes a batch; a second worker is warm. Recovery time is
from the kill to the moment that batch's results are stored by the other worker. What
controls it: the batch's deadline (UMEVO_TASK_TIMEOUT_S, default 6 s, stretched for big
batches) plus the coordinator's check interval (0.25 s). Target: under 10 s. Needs Redis.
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
            if recovered < 0.5:
                return once(redis_url)  # the job had finished before the kill landed: again
            return recovered
        finally:
            for proc in (doomed, rescuer):
                if proc is not None and proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
            executor.close()
            redis.delete(f"umevo:results:{queue}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--redis-url", default=os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    times = [once(args.redis_url) for _ in range(args.repeats)]
    figures: dict[str, Any] = {
        "benchmark": "recovery_time",
        "recovery_s": times,
        "recovery_s_max": max(times),
        "task_timeout_s": Settings().task_timeout_s,
        "check_interval_s": CoordinatorConfig().check_interval_s,
    }
    print(
        json.dumps(figures) if args.json else "\n".join(f"{k:>18}  {v}" for k, v in figures.items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
