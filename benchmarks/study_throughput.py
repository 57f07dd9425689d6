"""A study's throughput: many experiments at once through the service, embedded (the local
process pool) and through Redis with two `umevo worker` processes, in executed robot-steps
per second against 2 x the single-core `umevo bench evaluate` figure measured in the same run.

    python benchmarks/study_throughput.py [--runs 8] [--generations 10] [--budget full]
        [--modes local,rq] [--repeats 2] [--json]

The workload: the first ``--runs`` runs of the paper study's plan (`core.study.plan`, the
``--budget`` sizes: ``full`` is the paper's 100 x 5 x 2000 generation, ``reduced`` the
committed reduced study's 30 x 3 x 1000), one seed each, cut to ``--generations``
generations, all submitted at once to one coordinator (as `umevo study` submits them to a
server), with the service's own settings (batches split over the workers, verification of RQ
results on). Modes alternate, ``--repeats`` times; `umevo bench evaluate` runs before and
after them, and the reference is 2 x the mean of its figures.

Per run: wall time from the first step to the last experiment completed; the robot-steps
the evaluations executed (from the stored terminations: a robot stopped at step s executed
s steps); the ratio (robot-steps / wall) / reference (target: at least 0.9); and where the
cores' time went, in core-seconds that add up to 2 x wall: the evaluations (the CPU the
workers report, `BatchResult.evaluation_cpu_s`), the workers beyond them, the coordinator
(this process), Redis, other processes on the machine, and idle. Also: the evaluation's own
speed (robot-steps per evaluation CPU second) against the bench figure, which tells a slower
workload (random organisers of an early GA) from a slower service; the ratio on the cores
that other processes left (robot-steps / (2 x wall - their CPU)) against the bench's speed
per CPU second; the workers' main threads' time (/proc/PID/schedstat): computing, waiting
for a core (other load) and waiting for work (gaps the service leaves), and the ratio had
they never waited for a core; and the coordinator's storage calls and their CPU. Each run
uses a fresh SQLite database and, for RQ, a private redis-server when one is installed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from redis import Redis  # noqa: E402

from benchmarks.service_cpu import (  # noqa: E402
    DEFAULT_REDIS_URL,
    EvaluationClock,
    PrivateRedis,
    StorageClock,
    executed_robot_steps,
    machine_cpu_s,
    processes_cpu_s,
    redis_cpu_s,
    schedstat_s,
    start_workers,
    wait_for_workers,
)
from benchmarks.study_throughput_executors import WarmLocal  # noqa: E402
from benchmarks.study_throughput_figures import (  # noqa: E402
    WORKERS,
    core_seconds,
    ratios,
    worker_time,
)
from benchmarks.study_throughput_report import report  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402
from core.study.plan import BUDGETS, study_plan  # noqa: E402
from server.cli.bench import bench_evaluate  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import migrate, sqlite_url_for  # noqa: E402

TARGET_RATIO = 0.9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="experiments at once")
    parser.add_argument("--generations", type=int, default=10, help="per experiment")
    parser.add_argument("--budget", choices=sorted(BUDGETS), default="full")
    parser.add_argument("--modes", default="local,rq", help="comma-separated: local, rq")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--bench-repeats", type=int, default=3)
    parser.add_argument(
        "--redis-url", help="default: a private redis-server, else " + DEFAULT_REDIS_URL
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or set(modes) - {"local", "rq"}:
        parser.error(f"--modes must name local and/or rq, not {args.modes!r}")
    if not 1 <= args.runs <= 60 or not 1 <= args.generations <= 500 or args.repeats < 1:
        parser.error("--runs 1..60, --generations 1..500, --repeats >= 1")
    if "rq" in modes and args.redis_url is None and PrivateRedis.available():
        with PrivateRedis() as url:
            figures = measure(args, modes, url)
        figures["redis"] = "private"
    else:
        figures = measure(args, modes, args.redis_url or DEFAULT_REDIS_URL)
        figures["redis"] = args.redis_url or DEFAULT_REDIS_URL
    print(json.dumps(figures) if args.json else report(figures))
    return 0


def workload(budget: str, runs: int, generations: int) -> list[ExperimentSpec]:
    """The first ``runs`` runs of the study's plan, one seed each, ``generations`` long."""
    plan = study_plan(BUDGETS[budget])  # type: ignore[index]
    first_seed = [run for run in plan if run.seed == plan[0].seed]
    specs = []
    for run in first_seed[:runs]:
        data = run.spec.model_dump(mode="json")
        data["ga"]["generations"] = generations
        specs.append(ExperimentSpec.model_validate(data))
    return specs


def measure(args: argparse.Namespace, modes: Sequence[str], redis_url: str) -> dict[str, Any]:
    specs = workload(args.budget, args.runs, args.generations)
    bench, bench_cpu = [_bench(args.bench_repeats)], []
    runs: dict[str, list[dict[str, Any]]] = {mode: [] for mode in modes}
    for _ in range(args.repeats):
        for mode in modes:
            runs[mode].append(run_once(specs, mode, redis_url))
    bench.append(_bench(args.bench_repeats))
    bench, bench_cpu = [b[0] for b in bench], [b[1] for b in bench]
    reference = WORKERS * statistics.mean(bench)
    for mode_runs in runs.values():
        for run in mode_runs:
            run.update(ratios(run, reference, statistics.mean(bench_cpu)))
    summary = {
        mode: {
            "ratio_median": statistics.median(r["ratio"] for r in mode_runs),
            "ratio_of_available_cores_median": statistics.median(
                r["ratio_of_available_cores"] for r in mode_runs
            ),
            "evaluation_speed_of_bench_median": statistics.median(
                r["evaluation_speed_of_bench"] for r in mode_runs
            ),
            "ratio_without_waiting_for_a_core_median": statistics.median(
                r["ratio_without_waiting_for_a_core"] for r in mode_runs
            ),
        }
        for mode, mode_runs in runs.items()
    }
    return {
        "benchmark": "study_throughput",
        "budget": args.budget,
        "runs": args.runs,
        "generations": args.generations,
        "workers": WORKERS,
        "load_average": list(os.getloadavg()),
        "bench_evaluate_robot_steps_per_s": bench,
        "bench_evaluate_robot_steps_per_cpu_s": bench_cpu,
        "reference_robot_steps_per_s": reference,
        "target_ratio": TARGET_RATIO,
        "modes": runs,
        "summary": summary,
        "target_met": {m: s["ratio_median"] >= TARGET_RATIO for m, s in summary.items()},
    }


def _bench(repeats: int) -> tuple[float, float]:
    """`umevo bench evaluate`'s figure (robot-steps per wall second, one process) and the
    same per CPU second of this process (what it is on a core of its own)."""
    started = time.process_time()
    figures = bench_evaluate(repeats=repeats)
    cpu_s = time.process_time() - started
    return figures["robot_steps_per_s"], figures["robot_steps"] * repeats / cpu_s


def run_once(specs: Sequence[ExperimentSpec], mode: str, redis_url: str) -> dict[str, Any]:
    """One pass of the workload through a fresh coordinator, database and executor."""
    with tempfile.TemporaryDirectory() as tmp:
        url = sqlite_url_for(Path(tmp))
        migrate.upgrade(url)
        storage = StorageClock.from_url(url)
        workers: list[subprocess.Popen[bytes]] = []
        redis: Redis | None = None
        queue = f"umevo-study-{uuid.uuid4().hex[:8]}"
        if mode == "rq":
            executor: Any = EvaluationClock(
                redis_url, queue=queue, results_key=f"umevo:results:{queue}"
            )
            redis = executor.connection
            workers = start_workers(redis_url, queue, WORKERS)
            wait_for_workers(executor.connection, queue, WORKERS)
            config = CoordinatorConfig(verify_results=True)  # as `umevo serve` with Redis
        else:
            executor = WarmLocal(WORKERS)
            config = CoordinatorConfig()
        coordinator: Coordinator | None = None
        try:
            ids = [
                storage.create_experiment(s.model_dump(mode="json"), s.seed, s.name).id
                for s in specs
            ]
            coordinator = Coordinator(storage, executor, config)
            freeze_startup_heap()
            pids = [p.pid for p in workers] or executor.process_ids()
            worker_cpu = processes_cpu_s(pids)
            redis_cpu = redis_cpu_s(redis) if redis is not None else 0.0
            busy, idle = machine_cpu_s()
            sched = schedstat_s(pids)
            started, cpu_started = time.perf_counter(), time.process_time()
            while coordinator.step():
                pass
            wall = time.perf_counter() - started
            coordinator_cpu = time.process_time() - cpu_started
            storage_cpu = storage.clock()
            sched_end = schedstat_s(pids)
            workers_now = processes_cpu_s(pids)
            workers_cpu = sum(workers_now[p] - worker_cpu.get(p, 0.0) for p in workers_now)
            redis_cpu = redis_cpu_s(redis) - redis_cpu if redis is not None else 0.0
            busy_end, idle_end = machine_cpu_s()
            evaluation = sum(executor.evaluation_cpu_s.values())
            steps, generations, status = 0, 0, set()
            for experiment_id, spec in zip(ids, specs, strict=True):
                record = storage.get_experiment(experiment_id)
                status.add(record.status.value)
                for g in range(record.current_generation):
                    generations += 1
                    for individual in storage.get_individuals(experiment_id, g):
                        assert individual.termination is not None
                        steps += executed_robot_steps(
                            spec.evaluation.steps, individual.termination["step"]
                        )
        finally:
            if coordinator is not None:
                coordinator.release_all()
            executor.close()
            for proc in workers:
                proc.terminate()
            for proc in workers:
                proc.wait(timeout=60)
            storage.close()
    if status != {"completed"}:
        raise RuntimeError(f"the workload ended {sorted(status)}, not completed")
    return {
        "mode": mode,
        "wall_s": wall,
        "robot_steps": steps,
        "generations": generations,
        "coordinator_storage": storage_cpu,
        "workers_s": worker_time(wall, WORKERS, sched_end[0] - sched[0], sched_end[1] - sched[1]),
        "core_s": core_seconds(
            wall,
            os.cpu_count() or 1,
            evaluation,
            workers_cpu,
            coordinator_cpu,
            redis_cpu,
            busy_end - busy,
            idle_end - idle,
        ),
    }


if __name__ == "__main__":
    sys.exit(main())
