"""The coordinator's own cost per generation: everything but the evaluations.

    python benchmarks/coordinator_cost.py [--generations 60] [--repeats 3]
        [--database-url URL] [--json]

A paper-size run (population 100, 5 copies, 2000 steps, one job per worker for two workers)
through the real coordinator and storage, with an executor that answers every job at once
with a valid synthetic result (fitness drawn from the chromosome's bytes, so the GA runs its
usual course). What is measured is therefore only what the service adds between and around
the evaluations: validating and storing results, telling and asking the GA, the generation
boundary's storage, building jobs. No Redis, no worker processes: the figure is steady on a
busy machine, where `service_overhead.py`'s end-to-end efficiency is not.

Figures: CPU and wall milliseconds per generation (best of `--repeats` runs), and per
generation the storage calls by name with their time, and each call's median, 90th
percentile and longest. Uses a temporary SQLite database unless
`--database-url` is given (each repeat creates its own experiment there).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.spec import ExperimentSpec  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.messages import EvaluationJob  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import SqlStorage, migrate, sqlite_url_for  # noqa: E402

WORKERS = 2
TERMINATIONS = ["collision", "collision_moving", "battery", "collision", "running"]


class InstantResults:
    """An executor whose every job is answered at once, as a worker would answer it."""

    def __init__(self) -> None:
        self.outbox: list[object] = []

    def submit(self, job: EvaluationJob) -> None:
        rows = job.chromosome_array()
        steps = job.spec["evaluation"]["steps"]
        results = []
        for b, row in enumerate(rows):
            draw = int.from_bytes(hashlib.blake2b(row.tobytes(), digest_size=8).digest(), "big")
            copies = [((draw >> (8 * k)) % 251) / 100.0 for k in range(5)]
            results.append(
                {
                    "index": job.first_index + b,
                    "fitness": math.fsum(copies),
                    "copy_fitness": copies,
                    "termination": TERMINATIONS,
                    "termination_step": [steps // (k + 2) for k in range(4)] + [-1],
                    "behaviour_share": [0.4, 0.3, 0.2, 0.1],
                }
            )
        self.outbox.append(
            {
                "experiment_id": job.experiment_id,
                "generation": job.generation,
                "batch": job.batch,
                "first_index": job.first_index,
                "attempt": job.attempt,
                "worker": "bench:1",
                "elapsed_s": 0.1,
                "results": results,
            }
        )

    def poll(self, timeout_s: float) -> list[object]:
        delivered, self.outbox = self.outbox[:1], self.outbox[1:]  # one result per poll
        return delivered

    def queue_depth(self) -> int:
        return len(self.outbox)

    def is_waiting(self, job_id: str) -> bool:
        return False

    def parallelism(self) -> int:
        return WORKERS

    def close(self) -> None:
        pass


class TimedStorage(SqlStorage):
    """SqlStorage that times each public call while `timing` is on."""

    timing = False

    def __getattribute__(self, name: str) -> Any:
        attribute = super().__getattribute__(name)
        if name.startswith("_") or not callable(attribute) or not self.timing:
            return attribute

        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return attribute(*args, **kwargs)
            finally:
                self.durations[name].append(time.perf_counter() - started)

        return timed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--database-url")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.generations < 2 or args.repeats < 1:
        parser.error("--generations must be at least 2 and --repeats at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        runs = [measure(url, args.generations) for _ in range(args.repeats)]
    best = min(runs, key=lambda run: run["cpu_ms_per_generation"])
    figures = {
        "benchmark": "coordinator_cost",
        "database": url.split(":", 1)[0],
        "generations": args.generations,
        "repeats": args.repeats,
        "cpu_ms_per_generation": best["cpu_ms_per_generation"],
        "wall_ms_per_generation": best["wall_ms_per_generation"],
        "cpu_ms_per_generation_all_runs": [r["cpu_ms_per_generation"] for r in runs],
        "storage_per_generation": best["storage_per_generation"],
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 0


def measure(url: str, generations: int) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(
        {
            "name": "coordinator-cost",
            "seed": 11,
            "ga": {"population_size": 100, "generations": generations},
            "evaluation": {"copies": 5, "steps": 2000},
        }
    )
    storage = TimedStorage.from_url(url)
    storage.durations = defaultdict(list)
    experiment = storage.create_experiment(spec.model_dump(mode="json"), spec.seed, spec.name)
    coordinator = Coordinator(storage, InstantResults(), CoordinatorConfig(poll_interval_s=0.0))
    freeze_startup_heap()  # as the service's processes do
    storage.timing = True
    wall, cpu = time.perf_counter(), time.process_time()
    final = coordinator.run_until_done(experiment.id, max_seconds=600)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    storage.timing = False
    if final.status != "completed":
        raise RuntimeError(f"the run ended {final.status}: {final.error}")
    storage.close()
    return {
        "cpu_ms_per_generation": 1000 * cpu / generations,
        "wall_ms_per_generation": 1000 * wall / generations,
        "storage_per_generation": {
            name: {
                "calls": len(durations) / generations,
                "ms": 1000 * sum(durations) / generations,
                "p50_ms": 1000 * float(np.percentile(durations, 50)),
                "p90_ms": 1000 * float(np.percentile(durations, 90)),
                "max_ms": 1000 * max(durations),
            }
            for name, durations in sorted(storage.durations.items(), key=lambda kv: -sum(kv[1]))
        },
    }


def print_report(figures: dict[str, Any]) -> None:
    runs = ", ".join(f"{v:.2f}" for v in figures["cpu_ms_per_generation_all_runs"])
    print(
        f"coordinator cost: {figures['generations']} generations of 100 x 5 x 2000 on "
        f"{figures['database']}, {WORKERS} jobs per generation, evaluations answered at once"
    )
    print(
        f"  {figures['cpu_ms_per_generation']:.2f} ms CPU and "
        f"{figures['wall_ms_per_generation']:.2f} ms wall per generation "
        f"(best of {figures['repeats']}: {runs} ms CPU)"
    )
    print("  storage per generation, and each call's p50 / p90 / max:")
    for name, row in figures["storage_per_generation"].items():
        print(
            f"    {name:30s} {row['calls']:5.2f} calls {row['ms']:6.2f} ms   "
            f"{row['p50_ms']:5.2f} / {row['p90_ms']:5.2f} / {row['max_ms']:5.2f} ms"
        )


if __name__ == "__main__":
    sys.exit(main())
