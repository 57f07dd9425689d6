"""Parallel efficiency measured with many workers whose evaluation is emulated, beside the
scaling model's prediction of the same run.

    python benchmarks/emulated_scale.py [--workers 2,8,16,32] [--experiments 50]
        [--generations 8] [--coordinators 1] [--database-url URL] [--costs FILE] [--json]

Runs the real service around emulated evaluations, for each W: a fresh Postgres database
(`umevo_emulated` unless --database-url names another; dropped and created again), a private
redis-server, W real `umevo worker` processes (`emulated_worker.py`: RQ, the worker's
lifecycle, decoding, the trajectory, the result's encoding and push all real; only the
simulator call replaced by a sleep as long as the real evaluation of the job's individuals
takes, their executed robot-steps / `evaluate_robot_steps_per_s` of the costs file, returning
the true results of a reference run computed beforehand with the real simulator, so that
the coordinator's verification re-evaluates and accepts them), then `--coordinators` real
`umevo coordinator` processes (each with UMEVO_COORDINATOR_MAX_EXPERIMENTS = ceil(E / C)
when C > 1, the documented way to share a study) on a study of `--experiments` paper-size
experiments (100 x 5 x 2000) of `--generations` generations, created in the database once
the workers have registered.

Efficiency, as the model defines it (`scaling_sim.Model.run`): the evaluation time inside the
window (the workers' sleeps, clipped to it) / (W x window), the window running from the
moment every experiment has finished its first generation to the moment the first finishes
its last (`generations.finished_at`). The model (`scaling_model.costs_for` on Postgres, the
costs file's figures) is run on the same scenario with the same workload: each generation's
individuals' times as the workers slept them (`scaling_sim.Scenario.workload`).

Also per point: the CPU each part took (coordinators, workers, Redis, the rest of the
machine, from /proc and INFO), the load average, and the database's writes (transactions
committed and bytes added to it, per second and per generation). The reference run is
cached in --reference-dir (default: the temporary directory) by a digest of the specs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.emulated_database import DatabaseWrites, fresh_database  # noqa: E402
from benchmarks.emulated_reference import (  # noqa: E402
    reference_path,
    reference_run,
    study_specs,
    workload,
)
from benchmarks.emulated_worker import intervals  # noqa: E402
from benchmarks.scaling_model import costs_for  # noqa: E402
from benchmarks.scaling_sim import Scenario, simulate  # noqa: E402
from benchmarks.service_cpu import (  # noqa: E402
    PrivateRedis,
    machine_cpu_s,
    processes_cpu_s,
    redis_cpu_s,
    wait_for_workers,
)

COSTS = REPO / "benchmarks" / "scaling_costs.json"
DEFAULT_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/umevo_emulated"
AGREEMENT = 0.05  # issue 22: the model within 0.05 of the measurement at every W


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="2,8,16,32", help="comma-separated W")
    parser.add_argument("--experiments", type=int, default=50)
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--coordinators", type=int, default=1)
    parser.add_argument("--database-url", default=DEFAULT_URL)
    parser.add_argument("--costs", type=Path, default=COSTS)
    parser.add_argument("--reference-dir", type=Path, default=Path(tempfile.gettempdir()))
    parser.add_argument("--model-seeds", type=int, default=3, help="model runs averaged")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    costs_data = json.loads(args.costs.read_text())
    rate = float(costs_data["figures"]["evaluate_robot_steps_per_s"]["value"])
    specs = study_specs(args.experiments, args.generations)
    reference = reference_path(specs, args.reference_dir)
    if not reference.is_file():
        print(f"reference run of {len(specs)} experiments -> {reference}", file=sys.stderr)
        reference_run(specs, reference, rate)
    times = workload(reference, rate)
    points = []
    for w in workers:
        print(f"W = {w} ...", file=sys.stderr, flush=True)
        point = measure(args, specs, reference, rate, w)
        point |= model(costs_data, times, args, w, point["warm_up_generations"])
        point["agrees"] = abs(point["measured_efficiency"] - point["model_efficiency"]) <= AGREEMENT
        points.append(point)
        print(
            f"W = {w}: measured {point['measured_efficiency']:.3f}, "
            f"model {point['model_efficiency']:.3f}",
            file=sys.stderr,
            flush=True,
        )
    figures = {
        "benchmark": "emulated_scale",
        "experiments": args.experiments,
        "generations": args.generations,
        "coordinators": args.coordinators,
        "database": "postgresql",
        "robot_steps_per_s": rate,
        "costs": str(args.costs),
        "cores": os.cpu_count(),
        "agreement": AGREEMENT,
        "points": points,
        "all_agree": all(p["agrees"] for p in points),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 0


def model(
    data: dict[str, Any],
    times: dict[tuple[int, int], Any],
    args: argparse.Namespace,
    w: int,
    warm_up: int,
) -> dict[str, Any]:
    """The scaling model on the measured scenario and workload (mean of --model-seeds runs:
    the seed only draws nothing but the order of ties here)."""
    costs = costs_for(data, "pg", "early-ga")
    outcomes = [
        simulate(
            costs,
            Scenario(
                workers=w,
                experiments=args.experiments,
                coordinators=args.coordinators,
                share_workers=True,
                generations=args.generations,
                seed=seed,
                warm_up=warm_up,
                workload=times,
            ),
        )
        for seed in range(args.model_seeds)
    ]
    mean = sum(o.efficiency for o in outcomes) / len(outcomes)
    last = outcomes[-1]
    return {
        "model_efficiency": mean,
        "model_window_s": last.window_s,
        "model_generations_per_s": sum(o.generations_per_s for o in outcomes) / len(outcomes),
        "model_utilisation": last.utilisation,
        "model_bottleneck": last.bottleneck,
    }


def _start(command: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("ab") as out:
        return subprocess.Popen(
            command, cwd=REPO, env=env, stdout=out, stderr=out, start_new_session=True
        )


def _stop(processes: list[subprocess.Popen[bytes]]) -> None:
    for proc in processes:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
    for proc in processes:
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def measure(
    args: argparse.Namespace, specs: list[Any], reference: Path, rate: float, w: int
) -> dict[str, Any]:
    from redis import Redis

    from server.storage import SqlStorage, migrate

    fresh_database(args.database_url)
    migrate.upgrade(args.database_url)
    storage = SqlStorage.from_url(args.database_url)
    with PrivateRedis() as redis_url, tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        queue = "umevo-emulated"
        env = os.environ | {
            "PYTHONPATH": str(REPO),
            "UMEVO_REDIS_URL": redis_url,
            "UMEVO_QUEUE": queue,
            "UMEVO_DATABASE_URL": args.database_url,
        }
        workers = [
            _start(
                [
                    sys.executable,
                    str(REPO / "benchmarks" / "emulated_worker.py"),
                    "--robot-steps-per-s",
                    str(rate),
                    "--log",
                    str(folder / f"w{k}.jsonl"),
                    str(reference),
                    "--",
                    "--name",
                    f"emulated-{k}",
                ],
                env,
                folder / f"w{k}.log",
            )
            for k in range(w)
        ]
        coordinators: list[subprocess.Popen[bytes]] = []
        redis = Redis.from_url(redis_url)
        try:
            _wait_registered(redis, queue, workers, folder)
            ids = [
                storage.create_experiment(s.model_dump(mode="json"), s.seed, s.name).id
                for s in specs
            ]
            seeds = {s.seed: k for k, s in enumerate(specs)}
            writes = DatabaseWrites(args.database_url)
            cap = math.ceil(len(specs) / args.coordinators)
            load_before = os.getloadavg()
            busy0, idle0 = machine_cpu_s()
            redis0 = redis_cpu_s(redis)
            worker0 = sum(processes_cpu_s([p.pid for p in workers]).values())
            started = time.time()
            for c in range(args.coordinators):
                extra = {"UMEVO_DATA_DIR": str(folder / f"c{c}")}
                if args.coordinators > 1:
                    extra["UMEVO_COORDINATOR_MAX_EXPERIMENTS"] = str(cap)
                coordinators.append(
                    _start(
                        [sys.executable, "-m", "server.cli.main", "coordinator"],
                        env | extra,
                        folder / f"c{c}.log",
                    )
                )
            done = _wait_done(storage, ids, coordinators, folder)
            total = time.time() - started
            coordinator_cpu = sum(processes_cpu_s([p.pid for p in coordinators]).values())
            worker_cpu = sum(processes_cpu_s([p.pid for p in workers]).values()) - worker0
            redis_cpu = redis_cpu_s(redis) - redis0
            busy1, idle1 = machine_cpu_s()
            load_after = os.getloadavg()
            db = writes.since()
        finally:
            _stop(coordinators)
            _stop(workers)
        sleeps = list(intervals(folder))
    ends, first_boundary = _generation_ends(storage, ids)
    storage.close()
    warm_up = _warm_up(ends, first_boundary)
    start = max(e[warm_up - 1] for e in ends)
    end = min(e[-1] for e in ends)
    window = end - start
    evaluating = sum(max(0.0, min(t1, end) - max(t0, start)) for _, _, t0, t1, _ in sleeps)
    generations = sum(1 for e in ends for t in e if start < t <= end)
    busy, idle = busy1 - busy0, idle1 - idle0
    ours = coordinator_cpu + worker_cpu + redis_cpu
    return {
        "workers": w,
        "measured_efficiency": evaluating / (w * window),
        "warm_up_generations": warm_up,
        "window_s": window,
        "total_wall_s": total,
        "completed": done,
        "generations_in_window": generations,
        # how far apart the experiments are where the window ends: generations each has done
        "generations_done_at_end": _spread([sum(1 for t in e if t <= end) for e in ends]),
        "generations_per_s": generations / window,
        "jobs": len(sleeps),
        "jobs_per_generation": len(sleeps) / sum(len(e) for e in ends),
        "seeds": sorted(seeds),
        "cpu_s": {
            "coordinators": coordinator_cpu,
            "workers": worker_cpu,
            "redis": redis_cpu,
            "rest_of_machine": busy - ours,
            "idle": idle,
        },
        "cpu_cores_busy": busy / total,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "database_writes": db | {"per_generation": _per(db, sum(len(e) for e in ends))},
    }


def _spread(counts: list[int]) -> dict[str, float]:
    return {"min": min(counts), "mean": sum(counts) / len(counts), "max": max(counts)}


def _per(db: dict[str, float], generations: int) -> dict[str, float]:
    return {
        "transactions": db["transactions"] / generations,
        "bytes": db["bytes"] / generations,
    }


def _wait_registered(
    redis: Any, queue: str, workers: list[subprocess.Popen[bytes]], folder: Path
) -> None:
    """Until every worker has registered (a batch size is counted from the live workers)."""
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        dead = [k for k, p in enumerate(workers) if p.poll() is not None]
        if dead:
            log = (folder / f"w{dead[0]}.log").read_text()[-2000:]
            raise RuntimeError(f"emulated worker {dead[0]} exited:\n{log}")
        try:
            wait_for_workers(redis, queue, len(workers), timeout_s=1)
            return
        except RuntimeError:
            continue
    raise RuntimeError(f"{len(workers)} workers did not register within 600 s")


def _wait_done(
    storage: Any, ids: list[str], coordinators: list[subprocess.Popen[bytes]], folder: Path
) -> bool:
    deadline = time.monotonic() + 3600
    while time.monotonic() < deadline:
        statuses = {storage.get_experiment(i).status for i in ids}
        if statuses <= {"completed"}:
            return True
        if statuses & {"failed", "cancelled"}:
            raise RuntimeError(f"an experiment ended {statuses}; see the logs in {folder}")
        for proc in coordinators:
            if proc.poll() is not None:
                raise RuntimeError(f"a coordinator exited {proc.returncode}; see {folder}")
        time.sleep(0.5)
    return False


def _warm_up(ends: list[list[float]], first_boundary: float) -> int:
    """Generations left out before the window: until every experiment's next generation
    starts after the coordinator's count of running experiments was first renewed
    (`RUNNING_COUNT_TTL_S` after its first boundary). Its first count sees only the experiments
    it has taken up so far (one, at the first boundary), so a study's first generations go
    out in batches sized for one experiment: a start-up transient, not the steady state."""
    from server.coordinator.base import RUNNING_COUNT_TTL_S

    renewed = first_boundary + RUNNING_COUNT_TTL_S + 0.5
    last = min(len(e) for e in ends)
    for g in range(1, last):
        if min(e[g - 1] for e in ends) >= renewed:
            if last - g < 3:
                break
            return g
    raise RuntimeError(
        f"the run is too short for a window after the start-up ({last} generations per "
        f"experiment, the count renewed at +{RUNNING_COUNT_TTL_S + 0.5:.1f} s): raise --generations"
    )


def _generation_ends(storage: Any, ids: list[str]) -> tuple[list[list[float]], float]:
    """Each experiment's generations' finishing times (epoch seconds), in order, and when
    the first generation 0 started."""
    from server.storage import NotFound

    first = min(storage.get_generation(i, 0).started_at.timestamp() for i in ids)
    out = []
    for experiment_id in ids:
        ends = []
        for g in range(storage.get_experiment(experiment_id).current_generation + 1):
            try:
                finished = storage.get_generation(experiment_id, g).finished_at
            except NotFound:  # a completed experiment's current_generation is one past
                break
            if finished is not None:
                ends.append(finished.timestamp())
        out.append(ends)
    return out, first


def print_report(figures: dict[str, Any]) -> None:
    print(
        f"study of {figures['experiments']} x {figures['generations']} generations, "
        f"{figures['coordinators']} coordinator(s), Postgres; emulated evaluation at "
        f"{figures['robot_steps_per_s'] / 1e6:.2f} M robot-steps/s"
    )
    print(f"  {'W':>4s} {'measured':>9s} {'model':>6s} {'cores busy':>10s} {'load':>5s}  limit")
    for p in figures["points"]:
        print(
            f"  {p['workers']:4d} {p['measured_efficiency']:9.3f} {p['model_efficiency']:6.3f} "
            f"{p['cpu_cores_busy']:10.2f} {p['load_average_after'][0]:5.2f}  "
            f"{p['model_bottleneck']}"
        )


if __name__ == "__main__":
    sys.exit(main())
