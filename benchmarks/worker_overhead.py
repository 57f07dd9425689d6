"""A worker's own CPU and Redis commands per job, beyond its evaluation: real `umevo worker`
processes fed paper-size jobs (100 x 5 x 2000, split in ``--jobs`` batches) by a real
`RQExecutor`, with only the simulator call stubbed, so that what is measured is all service.

    python benchmarks/worker_overhead.py [--workers 2] [--jobs 2] [--generations 60]
        [--rounds 3] [--gap-ms 10] [--worker-tree PATH[,PATH...]] [--json]

Each round runs ``--generations`` generations (after a few of warm-up) with the workers of
each checkout named by ``--worker-tree`` in turn (interleaved, so that a loaded machine spoils
all of them alike), against a private redis-server; the medians over the rounds are reported.
Per job:

- the workers' process CPU (/proc) less the evaluation CPU their results report, and its
  system (kernel) part;
- Redis's CPU (INFO), the coordinator's commands (this process) included;
- the Redis commands and round trips the workers' connections sent, by command (MONITOR,
  over 10 more generations, as it costs Redis CPU: a MULTI ... EXEC block is one round trip).

Between generations the coordinator waits ``--gap-ms`` (its own work per generation), so that
workers wait for jobs as they do in a run. With ``UMEVO_BENCH_PHASES=DIR`` each worker writes
the thread CPU of its phases (`PHASES`) there as JSON, with ``UMEVO_BENCH_PROFILE=DIR`` a
cProfile of its thread CPU.

The stub (`_StubEvaluation`, in the worker processes this script starts only) returns results
of the right shapes at once; everything else a worker does per job runs as in production
(RQ's dequeue, the refusal check, `worker.lifecycle`'s two transactions, decoding, the carried
trajectory, encoding, pushing). Nothing in `core/`, `server/` or `worker/` knows of it.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Any

SCRIPT = Path(__file__).resolve()
REPO = SCRIPT.parents[1]
sys.path.insert(0, str(REPO))

COORDINATOR_CLIENT = "umevo-bench-coordinator"
WARM_UP_GENERATIONS = 5  # before the CPU is measured
MONITORED_GENERATIONS = 10  # after it, their Redis commands counted


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--jobs", type=int, default=2, help="jobs per generation of 100")
    parser.add_argument("--generations", type=int, default=60, help="measured, after warm-up")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--gap-ms", type=float, default=10.0)
    parser.add_argument("--worker-tree", default=str(REPO), help="checkouts, comma-separated")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.generations < 1:
        parser.error("--generations must be at least 1")
    trees = [Path(t).resolve() for t in args.worker_tree.split(",")]
    from benchmarks.service_cpu import PrivateRedis

    runs: dict[str, list[dict[str, Any]]] = {str(t): [] for t in trees}
    with PrivateRedis() as url:
        for _ in range(args.rounds):
            for tree in trees:
                runs[str(tree)].append(measure(url, tree, args))
    figures = {
        "benchmark": "worker_overhead",
        "workers": args.workers,
        "jobs_per_generation": args.jobs,
        "generations": args.generations,
        "trees": {tree: summary(rows) for tree, rows in runs.items()},
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for tree, s in figures["trees"].items():
            print(
                f"{tree}: worker {s['worker_cpu_ms_per_job']:.2f} ms/job (runs "
                f"{', '.join(f'{v:.2f}' for v in s['runs_worker_cpu_ms_per_job'])}), Redis "
                f"{s['redis_cpu_ms_per_job']:.2f} ms/job, worker commands "
                f"{s['worker_commands_per_job']:.1f}/job in {s['worker_round_trips_per_job']:.1f}"
                f" round trips, coordinator {s['coordinator_commands_per_job']:.1f}/job"
            )
            print(f"    {s['worker_commands_by_name_per_job']}")
    return 0


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        if isinstance(values[0], float | int):
            out[key] = statistics.median(values)
            out[f"runs_{key}"] = values
    out["worker_commands_by_name_per_job"] = rows[-1]["commands_by_name"]
    return out


def measure(url: str, tree: Path, args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np
    from redis import Redis

    from benchmarks.service_cpu import processes_cpu_s, redis_cpu_s, wait_for_workers
    from core.evaluation.organiser import genome_layout
    from core.spec import ExperimentSpec
    from server.execution.messages import EvaluationJob
    from server.execution.rq_executor import RQExecutor

    queue = f"umevo-bench-{uuid.uuid4().hex[:8]}"
    results_key = f"umevo:results:{queue}"
    env = os.environ | {"PYTHONPATH": str(tree)}
    workers = [
        subprocess.Popen(
            [sys.executable, str(SCRIPT), "--_worker", url, queue, f"{queue}-{k}"],
            cwd=tree,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for k in range(args.workers)
    ]
    spec = ExperimentSpec.model_validate(
        {"seed": 3, "ga": {"population_size": 100}, "evaluation": {"copies": 5, "steps": 2000}}
    )
    n_genes = genome_layout(spec.organiser).n_genes
    rng = np.random.default_rng(5)
    size = -(-100 // args.jobs)
    try:
        coordinator_url = f"{url}?client_name={COORDINATOR_CLIENT}"
        redis = Redis.from_url(coordinator_url)  # the benchmark's own clocks: not a worker's
        wait_for_workers(redis, queue, args.workers)
        with RQExecutor(coordinator_url, queue=queue, results_key=results_key) as executor:
            monitor = Monitor(url)
            sampled: dict[str, float] = {}
            evaluation_cpu = 0.0
            end = WARM_UP_GENERATIONS + args.generations
            for g in range(end + MONITORED_GENERATIONS):
                if g == WARM_UP_GENERATIONS:
                    sampled = {
                        "workers": sum(processes_cpu_s([p.pid for p in workers]).values()),
                        "workers_sys": _system_cpu_s([p.pid for p in workers]),
                        "redis": redis_cpu_s(redis),
                    }
                elif g == end:  # MONITOR costs Redis CPU: the commands are counted apart
                    workers_cpu = sum(processes_cpu_s([p.pid for p in workers]).values())
                    workers_sys = _system_cpu_s([p.pid for p in workers])
                    redis_cpu = redis_cpu_s(redis)
                    monitor.start()
                chromosomes = rng.uniform(-1, 1, (100, n_genes))
                jobs = [
                    EvaluationJob.build(
                        experiment_id=queue,
                        generation=g,
                        batch=b,
                        first_index=b * size,
                        attempt=1,
                        spec=spec,
                        generation_seed=1000 + g,
                        chromosomes=chromosomes[b * size : (b + 1) * size],
                    )
                    for b in range((100 + size - 1) // size)
                ]
                executor.submit_many(jobs)
                got = 0
                while got < len(jobs):
                    for item in executor.poll(5.0):
                        if not isinstance(item, dict) or "arrays" not in item:
                            raise RuntimeError(f"a worker sent {str(item)[:300]}")
                        got += 1
                        if WARM_UP_GENERATIONS <= g < end:
                            evaluation_cpu += float(item["evaluation_cpu_s"])
                time.sleep(args.gap_ms / 1000)
            counted = monitor.stop()
    finally:
        for proc in workers:
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in workers:
            proc.wait(timeout=60)
    n_jobs = args.generations * len(jobs)
    monitored = MONITORED_GENERATIONS * len(jobs)
    return {
        "worker_cpu_ms_per_job": (
            1000 * (workers_cpu - sampled["workers"] - evaluation_cpu) / n_jobs
        ),
        "worker_system_cpu_ms_per_job": 1000 * (workers_sys - sampled["workers_sys"]) / n_jobs,
        "redis_cpu_ms_per_job": 1000 * (redis_cpu - sampled["redis"]) / n_jobs,
        "worker_commands_per_job": counted["worker_commands"] / monitored,
        "worker_round_trips_per_job": counted["worker_round_trips"] / monitored,
        "coordinator_commands_per_job": counted["coordinator_commands"] / monitored,
        "commands_by_name": {
            name: round(n / monitored, 2) for name, n in counted["worker_by_name"].most_common()
        },
    }


def _system_cpu_s(pids: list[int]) -> float:
    """The kernel's share of the processes' CPU (system time, /proc/PID/stat)."""
    from benchmarks.service_cpu import CLOCK_TICK_S

    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[12])
    return total * CLOCK_TICK_S


class Monitor:
    """Redis MONITOR in a thread: the commands of every client but the coordinator's (named
    `COORDINATOR_CLIENT`), and their round trips (a MULTI ... EXEC block counts as one)."""

    def __init__(self, url: str) -> None:
        from redis import Redis

        self.redis = Redis.from_url(url)
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._commands: Counter[tuple[str, str]] = Counter()  # (client, command)
        self._round_trips: Counter[str] = Counter()

    def start(self) -> None:
        self._thread.start()
        self._ready.wait(5)

    def _run(self) -> None:
        in_multi: set[str] = set()
        with self.redis.monitor() as monitor:
            self._ready.set()
            for event in monitor.listen():
                if self._stop.is_set():
                    return
                if event.get("client_type") == "lua":  # inside a script: its EVALSHA counts
                    continue
                client = f"{event.get('client_address')}:{event.get('client_port')}"
                words = str(event.get("command", "")).split()
                name = words[0].lower() if words else ""
                self._commands[client, name] += 1
                if name == "multi":
                    in_multi.add(client)
                elif name in ("exec", "discard"):
                    in_multi.discard(client)
                    self._round_trips[client] += 1
                elif client not in in_multi:
                    self._round_trips[client] += 1

    def stop(self) -> dict[str, Any]:
        coordinator = {
            c["addr"] for c in self.redis.client_list() if c.get("name") == COORDINATOR_CLIENT
        }
        self._stop.set()
        self.redis.echo("stop")  # one more event, so that the listener sees the stop
        self._thread.join(10)
        by_name: Counter[str] = Counter()
        out: dict[str, Any] = {"coordinator_commands": 0, "worker_commands": 0}
        for (client, name), n in self._commands.items():
            if client in coordinator:
                out["coordinator_commands"] += n
            else:
                out["worker_commands"] += n
                by_name[name] += n
        out["worker_round_trips"] = sum(
            n for client, n in self._round_trips.items() if client not in coordinator
        )
        out["worker_by_name"] = by_name
        return out


class _StubEvaluation:
    """`server.execution.batch.evaluate` answered at once with results of the right shapes."""

    def __call__(self, spec: Any, chromosomes: Any, generation_seed: int) -> Any:
        import numpy as np

        from core.evaluation.evaluate import EvaluationResult
        from core.evaluation.organiser import genome_layout

        rows, copies = len(chromosomes), spec.evaluation.copies
        behaviours = genome_layout(spec.organiser).behaviours
        rng = np.random.default_rng(generation_seed)
        share = rng.uniform(0, 1, (rows, len(behaviours)))
        return EvaluationResult(
            fitness=rng.uniform(0, 10, rows),
            copy_fitness=rng.uniform(0, 10, (rows, copies)),
            termination=np.zeros((rows, copies), dtype=np.int8),
            termination_step=rng.integers(-1, 2000, (rows, copies)),
            behaviour_share=share / share.sum(axis=1, keepdims=True),
            behaviours=tuple(behaviours),
        )


#: What `UMEVO_BENCH_PHASES=DIR` times in a worker (thread CPU, per call): (module, name).
PHASES = (
    ("worker.worker.UmevoWorker", "dequeue_job_and_maintain_ttl"),
    ("worker.refusal", "refusal"),
    ("worker.lifecycle", "start"),
    ("worker.jobs", "evaluate_batch"),
    ("worker.jobs", "_receive_trajectory"),
    ("server.execution.batch", "evaluate_job"),
    ("worker.lifecycle", "finish"),
)


def _time_phases(out: Path) -> Any:
    """Wrap each of `PHASES` with a thread-CPU clock; returns a function that writes the
    totals to ``out`` as JSON."""
    import importlib

    totals: dict[str, list[float]] = {}

    def timed(label: str, function: Any) -> Any:
        row = totals.setdefault(label, [0, 0.0])

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            started = time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                row[0] += 1
                row[1] += time.thread_time() - started

        return wrapper

    for owner, name in PHASES:
        module_name, _, class_name = owner.rpartition(".")
        if class_name[:1].isupper():
            target: Any = getattr(importlib.import_module(module_name), class_name)
        else:
            target = importlib.import_module(owner)
        setattr(target, name, timed(f"{owner}.{name}", getattr(target, name)))
    return lambda: out.write_text(json.dumps(totals))


def _worker(url: str, queue: str, name: str) -> None:
    import server.execution.batch
    from worker.worker import run_worker

    server.execution.batch.evaluate = _StubEvaluation()
    phases_dir = os.environ.get("UMEVO_BENCH_PHASES")
    if phases_dir:
        write = _time_phases(Path(phases_dir) / f"{name}.json")
        try:
            run_worker(url, [queue], name=name)
        finally:
            write()
        return
    profile_dir = os.environ.get("UMEVO_BENCH_PROFILE")  # cProfile of the worker's CPU
    if not profile_dir:
        run_worker(url, [queue], name=name)
        return
    import cProfile

    profile = cProfile.Profile(time.thread_time)
    profile.enable()
    try:
        run_worker(url, [queue], name=name)
    finally:
        profile.disable()
        profile.dump_stats(str(Path(profile_dir) / f"{name}.prof"))


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--_worker":
        # Run from the checkout under test (its PYTHONPATH), not this script's.
        sys.path.remove(str(REPO))
        sys.path.insert(0, os.environ.get("PYTHONPATH", str(REPO)))
        _worker(*sys.argv[2:])
        sys.exit(0)
    sys.exit(main())
