"""Service overhead: paper-size generations (100 x 5 x 2000) of a real GA run through the
coordinator, storage and RQ with real `umevo worker` processes, against the same evaluations
in one process.

    python benchmarks/service_overhead.py [--workers 2] [--generations 64] [--window 8]
        [--batch-size auto|N] [--database-url URL] [--serial-repeats 2] [--json]

One run of `--generations` generations (after generation 0, which warms the workers and is
not counted) is measured over two windows of `--window` generations:

- "early-ga": generations 1.. of a fresh run. Random organisers die young, so a generation
  is little work (~0.1 s in one process): the hardest case for overhead.
- "evolved": the last generations, whose evolved organisers live much longer (the mean
  robot life is printed), as in the steady state of a real run.

Figures per window:

- parallel efficiency = serial / (workers x wall). "serial" is the CPU time `evaluate` takes
  for the window's populations in this process (best of `--serial-repeats`, after the
  workers have stopped); "wall" runs from the last stored result of the generation before
  the window to the last stored result of its last generation, so it includes everything the
  service does between generations (GA step, storage, dispatch). Also printed: the efficiency
  inside generations (first job sent to last result stored, gaps left out), the median of the
  generations' own efficiencies (a burst of other work on a shared machine spoils one or two
  generations of a window, not the median), and the efficiency of the cores that other
  processes on the machine left free (serial / (cores x wall - their CPU)): on a shared
  machine, what the service would reach on its own, roughly.
- between generations: from the last stored result of a generation to the first job of the
  next.
- the coordinator's garbage collections over the whole run: how many, their total and the
  longest pause (a full collection lands wherever allocation triggers it, often between two
  generations).
- overhead per job = (workers x wall - serial) / jobs: all lost capacity, per job.
- the spread of the individuals' work (`individual_work_cv`: the coefficient of variation
  of the robot-steps their copies executed, mean over the window's generations): how uneven
  equal-sized batches are (`scaling_model.py` draws individuals' evaluation times with it).
- where the cores' time went, per generation: the workers' CPU (of which `serial` is the
  useful part), the coordinator's (this process), Redis's, other processes on the machine
  (with --database-url, the database server's CPU is among them), and idle, from /proc and
  Redis INFO at the window's ends. They add up to cores x wall. On a busy machine the same
  evaluation costs more CPU time while others run, so "workers beyond serial" is noisy (it
  can even come out negative).

- the service's CPU per evaluation CPU (issue 13, target 1: at most 5 %), in three parts:
  the coordinator (this process's CPU), the workers beyond their evaluations (their process
  CPU minus the evaluation CPU their results report, `BatchResult.evaluation_cpu_s`: the
  evaluation thread's own, the moving obstacles' trajectory left out, so every trajectory a
  worker computes counts as the service's; with trajectories carried, the default, the
  coordinator computes one per generation, in its part), and Redis (INFO's used_cpu_sys +
  used_cpu_user).

Targets: parallel efficiency >= 0.9 and under 50 ms between generations, on each window
(`targets_met`); service CPU at most 5 % of the evaluation CPU (`service_target_met`, on the
evolved window, the steady state of a paper-size run). Redis: a private redis-server on a
free port when redis-server is installed (so its CPU is this benchmark's alone), else
--redis-url (default UMEVO_TEST_REDIS_URL or redis://127.0.0.1:6379/0). Uses a temporary
SQLite database unless --database-url is given. Every fitness the service stored is checked
against the in-process evaluation, bit for bit.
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
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from redis import Redis  # noqa: E402

from benchmarks.service_cpu import (  # noqa: E402
    DEFAULT_REDIS_URL,
    TARGET_SHARE,
    EvaluationClock,
    PrivateRedis,
    service_share,
    start_workers,
    wait_for_workers,
)
from benchmarks.service_overhead_clocks import GarbageCollections, Recorder  # noqa: E402
from benchmarks.service_overhead_figures import (  # noqa: E402
    TARGET_BETWEEN_MS,
    TARGET_EFFICIENCY,
    individual_work,
    measure_serial_times,
    robot_life,
    service_per_generation,
    window_figures,
)
from benchmarks.service_overhead_report import print_report  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import SqlStorage, migrate, sqlite_url_for  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--generations", type=int, default=64, help="measured, after gen 0")
    parser.add_argument("--window", type=int, default=8, help="generations per workload")
    parser.add_argument(
        "--batch-size", default="auto", help="chromosomes per job, or auto (the default)"
    )
    parser.add_argument("--serial-repeats", type=int, default=2)
    parser.add_argument(
        "--redis-url", help="default: a private redis-server, else " + DEFAULT_REDIS_URL
    )
    parser.add_argument("--database-url")
    parser.add_argument(
        "--worker-tree",
        default=str(REPO),
        help="run the workers from this checkout (to compare worker versions in one run)",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not 1 <= args.window <= args.generations // 2:
        parser.error("--window must be between 1 and half of --generations")
    if args.redis_url is None and PrivateRedis.available():
        with PrivateRedis() as url:
            args.redis_url = url
            figures = measure(args)
        figures["redis"] = "private"
    else:
        args.redis_url = args.redis_url or DEFAULT_REDIS_URL
        figures = measure(args)
        figures["redis"] = args.redis_url
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 0


def _stop(workers: list[subprocess.Popen[bytes]]) -> None:
    for proc in workers:
        os.killpg(proc.pid, signal.SIGTERM)
    for proc in workers:
        proc.wait(timeout=60)


def measure(args: argparse.Namespace) -> dict[str, Any]:
    generations = args.generations
    windows = {
        "early-ga": (1, args.window),
        "evolved": (generations - args.window + 1, generations),
    }
    batch_size = None if args.batch_size == "auto" else int(args.batch_size)
    spec_json = {
        "name": "service-overhead",
        "seed": 11,
        "ga": {"population_size": 100, "generations": generations + 1},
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
        workers = start_workers(args.redis_url, queue, args.workers, Path(args.worker_tree))
        wait_for_workers(Redis.from_url(args.redis_url), queue, args.workers)
        recorder = Recorder(
            worker_pids=[p.pid for p in workers],
            redis=Redis.from_url(args.redis_url),
            sample_at={g for a, b in windows.values() for g in (a - 1, b)},
        )
        try:
            with EvaluationClock(args.redis_url, queue=queue, results_key=results_key) as executor:
                config = CoordinatorConfig(batch_size=batch_size)  # as `umevo serve` runs it
                coordinator = Coordinator(storage, executor, config, on_event=recorder)
                freeze_startup_heap()  # as `umevo serve` and `umevo coordinator` do
                started, cpu_started = time.perf_counter(), time.process_time()
                with GarbageCollections() as collections:
                    final = coordinator.run_until_done(experiment.id, max_seconds=1800)
                total_wall = time.perf_counter() - started
                coordinator_cpu = time.process_time() - cpu_started
                executor.connection.delete(results_key)
        finally:
            _stop(workers)
        assert final.status == "completed", final.status

        populations = {}
        for g in range(1, generations + 1):
            individuals = storage.get_individuals(experiment.id, g)
            populations[g] = (
                np.array([i.chromosome for i in individuals]),
                np.array([i.fitness for i in individuals], dtype=np.float64),
                storage.get_generation(experiment.id, g).seed,
                float(np.mean([robot_life(i.termination, spec) for i in individuals])),
                np.array([individual_work(i.termination, spec) for i in individuals]),
            )
    serial = measure_serial_times(spec, populations, windows, args.serial_repeats)
    figures: dict[str, Any] = {
        "benchmark": "service_overhead",
        "workers": args.workers,
        "batch_size": args.batch_size,
        "database": "sqlite" if args.database_url is None else url.split(":", 1)[0],
        "generations": generations,
        "total_wall_s": total_wall,
        "coordinator_cpu_share_of_wall": coordinator_cpu / total_wall,
        "coordinator_gc": collections.figures(),
        "targets": {"parallel_efficiency": TARGET_EFFICIENCY, "between_ms": TARGET_BETWEEN_MS},
        "workloads": {},
    }
    for name, (a, b) in windows.items():
        window = window_figures(recorder, serial, populations, a, b, args.workers)
        evaluation = sum(executor.evaluation_cpu_s[(experiment.id, g)] for g in range(a, b + 1))
        window["evaluation_cpu_from"] = "workers"
        if evaluation == 0:  # workers that do not report it: this process's serial CPU
            evaluation = sum(serial[g] for g in range(a, b + 1))
            window["evaluation_cpu_from"] = "serial"
        start, end = recorder.samples.get(a - 1), recorder.samples.get(b)
        if start is not None and end is not None and evaluation > 0:
            serial_s = sum(serial[g] for g in range(a, b + 1))
            # The same account against this process's serial CPU (one trajectory per
            # generation included): comparable with workers that do not report theirs.
            window["service_share_of_serial"] = (
                end.coordinator_cpu
                - start.coordinator_cpu
                + end.workers_cpu
                - start.workers_cpu
                - serial_s
                + end.redis_cpu
                - start.redis_cpu
            ) / serial_s
            window["service_cpu"] = service_per_generation(
                service_share(
                    evaluation,
                    end.coordinator_cpu - start.coordinator_cpu,
                    end.workers_cpu - start.workers_cpu,
                    end.redis_cpu - start.redis_cpu,
                ),
                b - a + 1,
                sum(len(recorder.submitted[g]) for g in range(a, b + 1)),
            )
        figures["workloads"][name] = window
    figures["targets_met"] = all(w["targets_met"] for w in figures["workloads"].values())
    evolved = figures["workloads"]["evolved"].get("service_cpu")
    figures["service_target"] = TARGET_SHARE
    figures["service_target_met"] = evolved is not None and evolved["service_share"] <= TARGET_SHARE
    return figures


if __name__ == "__main__":
    sys.exit(main())
