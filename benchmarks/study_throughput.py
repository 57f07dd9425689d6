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
import contextlib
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
    EvaluationClock,
    PrivateRedis,
    StorageClock,
    process_cpu_s,
    redis_cpu_s,
)
from core.spec import ExperimentSpec  # noqa: E402
from core.study.plan import BUDGETS, study_plan  # noqa: E402
from server.cli.bench import bench_evaluate  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.local import LocalExecutor  # noqa: E402
from server.execution.rq_workers import live_workers  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import migrate, sqlite_url_for  # noqa: E402

TARGET_RATIO = 0.9
WORKERS = 2
DEFAULT_REDIS_URL = os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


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


def ratios(run: dict[str, Any], reference: float, bench_per_cpu_s: float) -> dict[str, float]:
    """The run's throughput against the reference (2 x bench), against what the cores other
    processes left could give, its evaluation's own speed against the bench's (per CPU
    second), and what it would be had its workers never waited for a core (their wall time
    then only computing and waiting for work)."""
    cores = run["core_s"]
    throughput = run["robot_steps"] / run["wall_s"]
    available_s = WORKERS * run["wall_s"] - cores["other processes"]
    workers = run["workers_s"]
    unhindered_wall_s = (workers["computing"] + workers["waiting for work"]) / WORKERS
    return {
        "robot_steps_per_s": throughput,
        "ratio": throughput / reference,
        "ratio_of_available_cores": run["robot_steps"] / (available_s * bench_per_cpu_s),
        "evaluation_speed_of_bench": run["robot_steps"] / cores["evaluation"] / bench_per_cpu_s,
        "ratio_without_waiting_for_a_core": run["robot_steps"]
        / unhindered_wall_s
        / (WORKERS * bench_per_cpu_s),
    }


def _bench(repeats: int) -> tuple[float, float]:
    """`umevo bench evaluate`'s figure (robot-steps per wall second, one process) and the
    same per CPU second of this process (what it is on a core of its own)."""
    started = time.process_time()
    figures = bench_evaluate(repeats=repeats)
    cpu_s = time.process_time() - started
    return figures["robot_steps_per_s"], figures["robot_steps"] * repeats / cpu_s


def worker_time(wall_s: float, workers: int, run_s: float, runqueue_s: float) -> dict[str, float]:
    """How the workers' main threads spent ``workers`` x ``wall_s`` (s): computing, runnable
    but waiting for a core (the machine's other load), and blocked: waiting for work."""
    return {
        "computing": run_s,
        "waiting for a core": runqueue_s,
        "waiting for work": max(0.0, workers * wall_s - run_s - runqueue_s),
    }


def _schedstat_s(pids: Sequence[int]) -> tuple[float, float]:
    """Time on a CPU and time runnable on a runqueue of the main threads of ``pids``."""
    run = wait = 0
    for pid in pids:
        with contextlib.suppress(OSError):
            fields = Path(f"/proc/{pid}/schedstat").read_text().split()
            run, wait = run + int(fields[0]), wait + int(fields[1])
    return run / 1e9, wait / 1e9


def executed_robot_steps(steps: int, termination_steps: Sequence[int]) -> int:
    """Robot-steps one individual's copies executed: a copy stopped at step s ran s steps,
    a survivor (-1) all of them."""
    return sum(steps if s < 0 else s for s in termination_steps)


def core_seconds(
    wall_s: float,
    cores: int,
    evaluation_s: float,
    workers_s: float,
    coordinator_s: float,
    redis_s: float,
    machine_busy_s: float,
    machine_idle_s: float,
) -> dict[str, float]:
    """Where ``cores`` x ``wall_s`` went (core-seconds): our processes' parts, the rest of
    the machine's busy time (other processes) and its idle time, scaled to add up exactly
    to cores x wall (/proc/stat counts in clock ticks)."""
    ours = workers_s + coordinator_s + redis_s
    parts = {
        "evaluation": evaluation_s,
        "workers beyond evaluation": workers_s - evaluation_s,
        "coordinator": coordinator_s,
        "redis": redis_s,
        "other processes": max(0.0, machine_busy_s - ours),
        "idle": machine_idle_s,
    }
    total = sum(parts.values())
    scale = cores * wall_s / total if total > 0 else 1.0
    return {name: value * scale for name, value in parts.items()}


def _machine_s() -> tuple[float, float]:
    """Busy and idle CPU time of all cores since boot (from /proc/stat)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = values[:8]
    busy = user + nice + system + irq + softirq + steal
    return busy * CLOCK_TICK_S, (idle + iowait) * CLOCK_TICK_S


def _cpu_of(pids: Sequence[int]) -> dict[int, float]:
    out = {}
    for pid in pids:
        with contextlib.suppress(OSError):
            out[pid] = process_cpu_s(pid)
    return out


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
            workers = _start_workers(redis_url, queue)
            _wait_for_workers(executor.connection, queue)
            config = CoordinatorConfig(verify_results=True)  # as `umevo serve` with Redis
        else:
            executor = _WarmLocal(WORKERS)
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
            worker_cpu = _cpu_of(pids)
            redis_cpu = redis_cpu_s(redis) if redis is not None else 0.0
            busy, idle = _machine_s()
            sched = _schedstat_s(pids)
            started, cpu_started = time.perf_counter(), time.process_time()
            while coordinator.step():
                pass
            wall = time.perf_counter() - started
            coordinator_cpu = time.process_time() - cpu_started
            storage_cpu = storage.clock()
            sched_end = _schedstat_s(pids)
            workers_now = _cpu_of(pids)
            workers_cpu = sum(workers_now[p] - worker_cpu.get(p, 0.0) for p in workers_now)
            redis_cpu = redis_cpu_s(redis) - redis_cpu if redis is not None else 0.0
            busy_end, idle_end = _machine_s()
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


class _WarmLocal(LocalExecutor):
    """The embedded executor, its processes started and their kernels loaded before the
    clock starts (a serving process keeps its pool across experiments); it adds up the
    evaluation CPU its results report."""

    def __init__(self, processes: int) -> None:
        super().__init__(processes)
        self.evaluation_cpu_s: dict[tuple[str, int], float] = {}
        from server.execution.batch import run_job

        pool = self._get_pool()
        warm = _warm_job()
        for future in [pool.submit(run_job, warm, "warm") for _ in range(4 * processes)]:
            future.result()

    def process_ids(self) -> list[int]:
        return list(self._get_pool()._processes)  # type: ignore[attr-defined]

    def poll(self, timeout_s: float) -> list[object]:
        raw = super().poll(timeout_s)
        for item in raw:
            if isinstance(item, dict) and "evaluation_cpu_s" in item:
                key = (str(item["experiment_id"]), int(item["generation"]))
                self.evaluation_cpu_s[key] = self.evaluation_cpu_s.get(key, 0.0) + float(
                    item["evaluation_cpu_s"]
                )
        return raw


def _warm_job() -> dict[str, Any]:
    import numpy as np

    from core.evaluation.organiser import genome_layout
    from server.execution.messages import EvaluationJob

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 50}})
    genes = genome_layout(spec.organiser).n_genes
    return EvaluationJob.build(
        experiment_id="warm",
        generation=0,
        batch=0,
        first_index=0,
        attempt=1,
        spec=spec,
        generation_seed=0,
        chromosomes=np.zeros((1, genes)),
    ).to_json_dict()


def _start_workers(redis_url: str, queue: str) -> list[subprocess.Popen[bytes]]:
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
        for k in range(WORKERS)
    ]


def _wait_for_workers(connection: Redis, queue: str, timeout_s: float = 120.0) -> None:
    """Until both workers have registered (they warm their kernels before they do)."""
    from rq import Queue

    deadline = time.monotonic() + timeout_s
    while len(live_workers(connection, queue=Queue(queue, connection=connection))) < WORKERS:
        if time.monotonic() > deadline:
            raise RuntimeError(f"{WORKERS} workers did not register within {timeout_s:.0f} s")
        time.sleep(0.2)


def report(figures: dict[str, Any]) -> str:
    bench = ", ".join(f"{v / 1e6:.2f}" for v in figures["bench_evaluate_robot_steps_per_s"])
    per_cpu = ", ".join(f"{v / 1e6:.2f}" for v in figures["bench_evaluate_robot_steps_per_cpu_s"])
    lines = [
        f"study throughput: {figures['runs']} experiments of the {figures['budget']} budget at "
        f"once, {figures['generations']} generations each, {figures['workers']} workers; load "
        "average " + ", ".join(f"{v:.1f}" for v in figures["load_average"]),
        f"reference: 2 x bench evaluate ({bench} M robot-steps/s, before and after) = "
        f"{figures['reference_robot_steps_per_s'] / 1e6:.2f} M robot-steps/s (per CPU "
        f"second: {per_cpu} M)",
    ]
    for mode, runs in figures["modes"].items():
        summary = figures["summary"][mode]
        met = "met" if figures["target_met"][mode] else "NOT met"
        lines.append(
            f"\n{mode}: ratio {summary['ratio_median']:.2f} (median of {len(runs)}; target "
            f"{figures['target_ratio']}: {met}); on the cores others left "
            f"{summary['ratio_of_available_cores_median']:.2f}; its workers never waiting "
            f"for a core {summary['ratio_without_waiting_for_a_core_median']:.2f}; the "
            f"evaluation itself runs at {summary['evaluation_speed_of_bench_median']:.2f} of "
            "bench speed per CPU second"
        )
        for run in runs:
            lines.append(
                f"  {run['wall_s']:6.1f} s, {run['robot_steps'] / 1e6:6.1f} M robot-steps, "
                f"{run['robot_steps_per_s'] / 1e6:5.2f} M/s, ratio {run['ratio']:.2f}; "
                "core-s: "
                + ", ".join(f"{name} {value:.1f}" for name, value in run["core_s"].items())
                + "; workers' s: "
                + ", ".join(f"{name} {value:.1f}" for name, value in run["workers_s"].items())
            )
            storage = list(run["coordinator_storage"].items())[:5]
            lines.append(
                "    coordinator's storage CPU per generation: "
                + ", ".join(
                    f"{name} {row['calls'] / run['generations']:.1f} calls "
                    f"{1000 * row['cpu_s'] / run['generations']:.1f} ms"
                    for name, row in storage
                )
            )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
