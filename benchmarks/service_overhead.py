"""Service overhead: paper-size generations (100 x 5 x 2000) through RQ with real
`umevo worker` processes, against the same evaluations in one process.

    python benchmarks/service_overhead.py [--workers 2] [--generations 4] [--batch-size 10] [--json]

Two workloads: "gen", a real GA run through the coordinator and storage (its random early
generations die young, so each generation is short: the hardest case for overhead), and
"longlived", the same paper-size generation of a hand-made organiser whose robots live long,
sent through the RQ executor with no GA (the steady state of a converged run). Reports the
parallel efficiency (serial time / (workers x wall)), the latency from the last stored result
of a generation to the first job of the next, and the overhead per job. Needs
Redis (UMEVO_TEST_REDIS_URL, default redis://127.0.0.1:6379/0); uses a temporary SQLite
database unless --database-url is given. Generation 0 warms the workers and is not counted.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.evaluation.evaluate import evaluate  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.messages import EvaluationJob  # noqa: E402
from server.execution.rq_executor import RQExecutor  # noqa: E402
from server.storage import SqlStorage, migrate, sqlite_url_for  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--generations", type=int, default=4)
    parser.add_argument("--batch-size", type=int, default=50)
    parser.add_argument(
        "--redis-url", default=os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
    )
    parser.add_argument("--database-url")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    figures = measure(args) | measure_longlived(args)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>36}  {value:,.4f}" if isinstance(value, float) else f"{key:>36}  {value}")
    return 0


def _start_workers(redis_url: str, queue: str, n: int) -> list[subprocess.Popen[bytes]]:
    env = os.environ | {"UMEVO_REDIS_URL": redis_url, "UMEVO_QUEUE": queue}
    return [
        subprocess.Popen(
            [sys.executable, "-m", "server.cli.main", "worker", "--name", f"{queue}-{k}"],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for k in range(n)
    ]


def measure(args: argparse.Namespace) -> dict[str, Any]:
    spec_json = {
        "name": "service-overhead",
        "seed": 11,
        "ga": {"population_size": 100, "generations": args.generations + 1},
        "evaluation": {"copies": 5, "steps": 2000},
    }
    spec = ExperimentSpec.model_validate(spec_json)
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        storage = SqlStorage.from_url(url)
        experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
        queue = f"umevo-bench-{uuid.uuid4().hex[:8]}"
        results_key = f"umevo:results:{queue}"
        workers = _start_workers(args.redis_url, queue, args.workers)
        events: dict[tuple[str, int], list[float]] = defaultdict(list)
        jobs_per_generation: dict[int, int] = defaultdict(int)

        def record(name: str, job: EvaluationJob) -> None:
            events[(name, job.generation)].append(time.perf_counter())
            if name == "submitted":
                jobs_per_generation[job.generation] += 1

        try:
            with RQExecutor(args.redis_url, queue=queue, results_key=results_key) as executor:
                config = CoordinatorConfig(batch_size=args.batch_size, poll_interval_s=0.01)
                coordinator = Coordinator(storage, executor, config, on_event=record)
                started = time.perf_counter()
                cpu_started = time.process_time()
                redis_cpu_started = _redis_cpu_s(executor)
                final = coordinator.run_until_done(experiment.id, max_seconds=1800)
                total_wall = time.perf_counter() - started
                coordinator_cpu = time.process_time() - cpu_started
                redis_cpu = _redis_cpu_s(executor) - redis_cpu_started
                executor.connection.delete(results_key)
        finally:
            for proc in workers:
                os.killpg(proc.pid, signal.SIGTERM)
            for proc in workers:
                proc.wait(timeout=60)
        assert final.status == "completed", final.status
        if os.environ.get("UMEVO_BENCH_TIMELINE"):
            for g in range(args.generations + 1):
                t0 = min(events[("submitted", g)])
                subs = [round(1000 * (x - t0), 1) for x in events[("submitted", g)]]
                stor = [round(1000 * (x - t0), 1) for x in events[("stored", g)]]
                who = sorted({i.worker for i in storage.get_individuals(experiment.id, g)})
                print(f"g{g}: submitted {subs} stored {stor} workers {who}", file=sys.stderr)

        serial, wall, latency = [], [], []
        for g in range(1, args.generations + 1):
            individuals = storage.get_individuals(experiment.id, g)
            population = np.array([i.chromosome for i in individuals])
            seed = storage.get_generation(experiment.id, g).seed
            t0 = time.perf_counter()
            evaluate(spec, population, seed)
            serial.append(time.perf_counter() - t0)
            wall.append(max(events[("stored", g)]) - min(events[("submitted", g)]))
            latency.append(min(events[("submitted", g)]) - max(events[("stored", g - 1)]))
        n_jobs = sum(jobs_per_generation[g] for g in range(1, args.generations + 1))
        busy = args.workers * sum(wall)
    return {
        "benchmark": "service_overhead",
        "workers": args.workers,
        "batch_size": args.batch_size,
        "generations_measured": args.generations,
        "serial_s_per_generation": float(np.mean(serial)),
        "wall_s_per_generation": float(np.mean(wall)),
        "parallel_efficiency": sum(serial) / busy,
        "between_generations_ms_mean": 1000 * float(np.mean(latency)),
        "between_generations_ms_max": 1000 * float(np.max(latency)),
        "overhead_ms_per_job": 1000 * (busy - sum(serial)) / n_jobs,
        "jobs_per_generation": n_jobs / args.generations,
        "total_wall_s": total_wall,
        "coordinator_cpu_share_of_wall": coordinator_cpu / total_wall,
        "redis_cpu_share_of_wall": redis_cpu / total_wall,
    }


def _redis_cpu_s(executor: RQExecutor) -> float:
    info = executor.connection.info("cpu")
    return float(info["used_cpu_sys"]) + float(info["used_cpu_user"])


def measure_longlived(args: argparse.Namespace) -> dict[str, Any]:
    from server.cli.bench import wander_avoid_chromosome

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 2000}})
    base = wander_avoid_chromosome(spec)
    population = base + np.random.default_rng(0).normal(0.0, 0.01, size=(100, base.size))
    queue = f"umevo-bench-{uuid.uuid4().hex[:8]}"
    results_key = f"umevo:results:{queue}"
    workers = _start_workers(args.redis_url, queue, args.workers)
    serial, wall = [], []
    try:
        with RQExecutor(args.redis_url, queue=queue, results_key=results_key) as executor:
            for g in range(args.generations + 1):
                jobs = [
                    EvaluationJob.build(
                        experiment_id=f"exp-bench-{queue[-8:]}",
                        generation=g,
                        batch=b,
                        first_index=first,
                        attempt=1,
                        spec=spec,
                        generation_seed=100 + g,
                        chromosomes=population[first : first + args.batch_size],
                    )
                    for b, first in enumerate(range(0, len(population), args.batch_size))
                ]
                t0 = time.perf_counter()
                for job in jobs:
                    executor.submit(job)
                received = 0
                while received < len(jobs):
                    received += len(executor.poll(5.0))
                if g > 0:  # generation 0 warms the workers
                    wall.append(time.perf_counter() - t0)
            executor.connection.delete(results_key)
    finally:
        for proc in workers:
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in workers:
            proc.wait(timeout=60)
    for g in range(1, args.generations + 1):
        t0 = time.perf_counter()
        evaluate(spec, population, 100 + g)
        serial.append(time.perf_counter() - t0)
    n_jobs = -(-len(population) // args.batch_size)
    busy = args.workers * sum(wall)
    return {
        "longlived_serial_s_per_generation": float(np.mean(serial)),
        "longlived_wall_s_per_generation": float(np.mean(wall)),
        "longlived_parallel_efficiency": sum(serial) / busy,
        "longlived_overhead_ms_per_job": 1000 * (busy - sum(serial)) / (n_jobs * args.generations),
    }


if __name__ == "__main__":
    sys.exit(main())
