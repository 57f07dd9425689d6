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
import gc
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from redis import Redis  # noqa: E402

from benchmarks.service_cpu import (  # noqa: E402
    TARGET_SHARE,
    EvaluationClock,
    PrivateRedis,
    process_cpu_s,
    redis_cpu_s,
    service_share,
)
from core.evaluation.evaluate import evaluate  # noqa: E402
from core.spec import ExperimentSpec  # noqa: E402
from server.coordinator import Coordinator, CoordinatorConfig  # noqa: E402
from server.execution.messages import EvaluationJob  # noqa: E402
from server.heap import freeze_startup_heap  # noqa: E402
from server.storage import SqlStorage, migrate, sqlite_url_for  # noqa: E402

TARGET_EFFICIENCY = 0.9
TARGET_BETWEEN_MS = 50.0
CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
DEFAULT_REDIS_URL = os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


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


@dataclass
class Sample:
    """Cumulative clocks at one instant (seconds)."""

    wall: float
    coordinator_cpu: float
    workers_cpu: float
    redis_cpu: float
    machine_busy: float
    machine_idle: float


@dataclass
class Recorder:
    """Timestamps of the coordinator's events, and clock samples at chosen generations' ends."""

    worker_pids: list[int]
    redis: Redis
    sample_at: set[int]
    submitted: dict[int, list[float]] = field(default_factory=lambda: defaultdict(list))
    stored: dict[int, list[float]] = field(default_factory=lambda: defaultdict(list))
    samples: dict[int, Sample] = field(default_factory=dict)

    def __call__(self, name: str, job: EvaluationJob) -> None:
        now = time.perf_counter()
        g = job.generation
        if name == "submitted":
            self.submitted[g].append(now)
            return
        self.stored[g].append(now)
        if g in self.sample_at and len(self.stored[g]) == len(self.submitted[g]):
            self.samples[g] = self.sample(now)

    def sample(self, wall: float) -> Sample:
        busy, idle = _machine_s()
        return Sample(
            wall=wall,
            coordinator_cpu=time.process_time(),
            workers_cpu=sum(process_cpu_s(pid) for pid in self.worker_pids),
            redis_cpu=redis_cpu_s(self.redis),
            machine_busy=busy,
            machine_idle=idle,
        )

    def end(self, g: int) -> float:
        return max(self.stored[g])


class GarbageCollections:
    """Times this process's garbage collections while the block runs (gc.callbacks)."""

    def __init__(self) -> None:
        self.durations: list[float] = []
        self._started = 0.0

    def _callback(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._started = time.perf_counter()
        else:
            self.durations.append(time.perf_counter() - self._started)

    def __enter__(self) -> GarbageCollections:
        gc.callbacks.append(self._callback)
        return self

    def __exit__(self, *exc: object) -> None:
        gc.callbacks.remove(self._callback)

    def figures(self) -> dict[str, Any]:
        return {
            "collections": len(self.durations),
            "total_ms": 1000 * sum(self.durations),
            "longest_ms": 1000 * max(self.durations, default=0.0),
        }


def _machine_s() -> tuple[float, float]:
    """Busy and idle CPU time of all cores since boot (from /proc/stat)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = values[:8]
    busy = user + nice + system + irq + softirq + steal
    return busy * CLOCK_TICK_S, (idle + iowait) * CLOCK_TICK_S


def _start_workers(
    redis_url: str, queue: str, n: int, tree: Path = REPO
) -> list[subprocess.Popen[bytes]]:
    env = os.environ | {"UMEVO_REDIS_URL": redis_url, "UMEVO_QUEUE": queue, "PYTHONPATH": str(tree)}
    return [
        subprocess.Popen(
            [sys.executable, "-m", "server.cli.main", "worker", "--name", f"{queue}-{k}"],
            cwd=tree,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for k in range(n)
    ]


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
        workers = _start_workers(args.redis_url, queue, args.workers, Path(args.worker_tree))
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
                float(np.mean([_life(i.termination, spec) for i in individuals])),
                np.array([_work(i.termination, spec) for i in individuals]),
            )
    serial = _serial_times(spec, populations, windows, args.serial_repeats)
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
        window = _window(recorder, serial, populations, a, b, args.workers)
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
            window["service_cpu"] = _per_generation(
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


def _per_generation(share: dict[str, float], generations: int, jobs: int) -> dict[str, float]:
    """`service_share`'s figures, with each CPU time also in ms per generation and per job."""
    out = dict(share)
    for name, seconds in share.items():
        if name.endswith("_cpu_s"):
            stem = name.removesuffix("_cpu_s")
            out[f"{stem}_ms_per_generation"] = 1000 * seconds / generations
            out[f"{stem}_ms_per_job"] = 1000 * seconds / jobs
    return out


def _life(termination: dict[str, Any] | None, spec: ExperimentSpec) -> float:
    """Mean steps its robots lived (a survivor's step is -1: it lived all of them)."""
    steps = [] if termination is None else termination["step"]
    return float(np.mean([spec.evaluation.steps if s < 0 else s for s in steps]))


def _work(termination: dict[str, Any] | None, spec: ExperimentSpec) -> float:
    """Robot-steps one individual's copies executed: its share of a generation's work."""
    steps = [] if termination is None else termination["step"]
    return float(sum(spec.evaluation.steps if s < 0 else s for s in steps))


def _cv(values: np.ndarray) -> float:
    return float(np.std(values) / np.mean(values))


def _serial_times(
    spec: ExperimentSpec,
    populations: dict[int, tuple[np.ndarray, np.ndarray, int, float, np.ndarray]],
    windows: dict[str, tuple[int, int]],
    repeats: int,
) -> dict[int, float]:
    """Best-of-`repeats` CPU time of evaluating each window generation in this process (one
    thread), with every fitness checked bit for bit against what the service stored."""
    evaluate(spec, populations[1][0][:1], 0)  # load the compiled kernels first
    times: dict[int, float] = {}
    for a, b in windows.values():
        for g in range(a, b + 1):
            chromosomes, stored, seed, *_ = populations[g]
            best = np.inf
            for _ in range(max(1, repeats)):
                t0 = time.process_time()  # CPU time: what other processes take is not counted
                result = evaluate(spec, chromosomes, seed)
                best = min(best, time.process_time() - t0)
                assert result.fitness.tobytes() == stored.tobytes(), f"generation {g} differs"
            times[g] = best
    return times


def _window(
    rec: Recorder,
    serial_times: dict[int, float],
    populations: dict[int, tuple[np.ndarray, np.ndarray, int, float, np.ndarray]],
    a: int,
    b: int,
    workers: int,
) -> dict[str, Any]:
    n = b - a + 1
    serial = sum(serial_times[g] for g in range(a, b + 1))
    wall = rec.end(b) - rec.end(a - 1)
    inside = sum(rec.end(g) - min(rec.submitted[g]) for g in range(a, b + 1))
    between = [1000 * (min(rec.submitted[g]) - rec.end(g - 1)) for g in range(a, b + 1)]
    jobs = sum(len(rec.submitted[g]) for g in range(a, b + 1))
    efficiency = serial / (workers * wall)
    per_generation = [
        serial_times[g] / (workers * (rec.end(g) - rec.end(g - 1))) for g in range(a, b + 1)
    ]
    out: dict[str, Any] = {
        "generations": [a, b],
        "mean_robot_life_steps": float(np.mean([populations[g][3] for g in range(a, b + 1)])),
        # The spread of the individuals' work (robot-steps executed), mean over the window's
        # generations: how uneven equal-sized batches are (the scaling model's stragglers).
        "individual_work_cv": float(np.mean([_cv(populations[g][4]) for g in range(a, b + 1)])),
        "serial_s_per_generation": serial / n,
        "wall_s_per_generation": wall / n,
        "parallel_efficiency": efficiency,
        "parallel_efficiency_within_generations": serial / (workers * inside),
        "parallel_efficiency_median_generation": float(np.median(per_generation)),
        "between_generations_ms_mean": float(np.mean(between)),
        "between_generations_ms_max": float(np.max(between)),
        "jobs_per_generation": jobs / n,
        "overhead_ms_per_job": 1000 * (workers * wall - serial) / jobs,
        "targets_met": bool(efficiency >= TARGET_EFFICIENCY and max(between) < TARGET_BETWEEN_MS),
    }
    start, end = rec.samples.get(a - 1), rec.samples.get(b)
    if start is not None and end is not None:
        cores = os.cpu_count() or 1

        def per_gen_ms(seconds: float) -> float:
            return 1000 * seconds / n

        workers_cpu = end.workers_cpu - start.workers_cpu
        coordinator = end.coordinator_cpu - start.coordinator_cpu
        redis_cpu = end.redis_cpu - start.redis_cpu
        busy = end.machine_busy - start.machine_busy
        out["cores_ms_per_generation"] = {
            "capacity (cores x wall)": per_gen_ms(cores * (end.wall - start.wall)),
            "serial evaluation (useful)": per_gen_ms(serial),
            "workers beyond serial": per_gen_ms(workers_cpu - serial),
            "coordinator": per_gen_ms(coordinator),
            "redis": per_gen_ms(redis_cpu),
            "other processes": per_gen_ms(busy - workers_cpu - coordinator - redis_cpu),
            "idle": per_gen_ms(end.machine_idle - start.machine_idle),
        }
        out["worker_cpu_beyond_serial_ms_per_job"] = 1000 * (workers_cpu - serial) / jobs
        # What the efficiency would be had the service had the machine to itself (roughly:
        # other processes also preempt workers unevenly).
        available = cores * (end.wall - start.wall) - (busy - workers_cpu - coordinator - redis_cpu)
        out["parallel_efficiency_of_available_cores"] = serial / available
    return out


def service_source(window: dict[str, Any]) -> str:
    if window.get("evaluation_cpu_from") == "serial":
        return "measured in one process: the workers do not report it"
    return "the workers report it"


def print_report(figures: dict[str, Any]) -> None:
    print(
        f"service overhead: {figures['workers']} workers, batch size {figures['batch_size']}, "
        f"{figures['database']}, {figures['generations']} generations in "
        f"{figures['total_wall_s']:.1f} s (coordinator CPU "
        f"{100 * figures['coordinator_cpu_share_of_wall']:.0f} % of a core)"
    )
    gc_figures = figures["coordinator_gc"]
    print(
        f"coordinator garbage collection: {gc_figures['collections']} collections, "
        f"{gc_figures['total_ms']:.1f} ms in all, the longest {gc_figures['longest_ms']:.1f} ms"
    )
    for name, w in figures["workloads"].items():
        a, b = w["generations"]
        print(
            f"\n{name}: generations {a}-{b}, robots live {w['mean_robot_life_steps']:.0f} "
            "steps on average"
        )
        rows = [
            ("serial (one process)", f"{w['serial_s_per_generation']:.3f} s/generation"),
            ("through the service", f"{w['wall_s_per_generation']:.3f} s/generation"),
            ("parallel efficiency", f"{w['parallel_efficiency']:.3f}"),
            ("  inside generations", f"{w['parallel_efficiency_within_generations']:.3f}"),
            (
                "  median generation",
                f"{w['parallel_efficiency_median_generation']:.3f} (robust to a burst of noise)",
            ),
            (
                "  of the cores not taken",
                f"{w.get('parallel_efficiency_of_available_cores', float('nan')):.3f} "
                "(by other processes on the machine)",
            ),
            (
                "between generations",
                f"{w['between_generations_ms_mean']:.1f} ms mean, "
                f"{w['between_generations_ms_max']:.1f} ms max",
            ),
            ("jobs per generation", f"{w['jobs_per_generation']:.1f}"),
            ("overhead per job", f"{w['overhead_ms_per_job']:.1f} ms"),
        ]
        if "worker_cpu_beyond_serial_ms_per_job" in w:
            rows.append(
                ("  of it workers' CPU", f"{w['worker_cpu_beyond_serial_ms_per_job']:.1f} ms")
            )
        for label, value in rows:
            print(f"  {label:28s} {value}")
        for label, value in w.get("cores_ms_per_generation", {}).items():
            print(f"    {label:26s} {value:7.1f} ms/generation")
        service = w.get("service_cpu")
        if service is not None:
            print(
                f"  service CPU per evaluation CPU: {100 * service['service_share']:.1f} % "
                f"(evaluation {service['evaluation_ms_per_generation']:.1f} ms/generation, "
                f"as {service_source(w)})"
            )
            print(
                f"    (against the serial CPU in one process: "
                f"{100 * w['service_share_of_serial']:.1f} %)"
            )
            for part in ("coordinator", "workers_beyond_evaluation", "redis"):
                print(
                    f"    {part.replace('_', ' '):26s} {service[part + '_ms_per_generation']:7.2f} "
                    f"ms/generation {service[part + '_ms_per_job']:6.2f} ms/job "
                    f"{100 * service[part + '_share']:5.2f} %"
                )
        met = "met" if w["targets_met"] else "NOT met"
        print(
            f"  target: efficiency >= {TARGET_EFFICIENCY} and < {TARGET_BETWEEN_MS:.0f} ms "
            f"between generations: {met}"
        )
    print(f"\nall targets met: {'yes' if figures['targets_met'] else 'no'}")
    print(
        f"service CPU at most {100 * figures['service_target']:.0f} % of the evaluation CPU "
        f"(evolved): {'met' if figures['service_target_met'] else 'NOT met'}"
    )


if __name__ == "__main__":
    sys.exit(main())
