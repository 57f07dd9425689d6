"""The measured costs the scaling model (`scaling_model.py`) runs on: measure them, and
assemble them into `benchmarks/scaling_costs.json`.

    python benchmarks/scaling_costs.py measure DIR [--repeats 3] [--redis-url URL]
        [--database-url URL]        # run every benchmark into DIR, then assemble
    python benchmarks/scaling_costs.py assemble DIR   # only assemble DIR's outputs
    python benchmarks/scaling_costs.py rq [--redis-url URL]   # RQ and worker micro-figures

`measure` runs, `--repeats` times each: `umevo bench evaluate --json`;
`coordinator_cost.py --json` with 2 and 20 jobs per generation, on SQLite and (with
`--database-url`) on Postgres; `service_overhead.py --json` with one and two workers, with two
workers at batch size 10, and (with `--database-url`) with two workers on Postgres; and
`rq` (below). Each figure in the JSON is the median over the repeats (the machine may be
shared: a median is robust to one noisy run), with every run's value, the command and the
date of its files, so anyone can re-measure and re-run the model.

`rq`, on a throwaway queue: the round trip of a PING; what submitting one evaluation job
through `RQExecutor` costs the coordinator (wall) and Redis (its CPU, from INFO), for jobs of
50 chromosomes and of 1 (the per-job and per-chromosome parts); what one job costs a real
`UmevoWorker` (in this process, in burst mode) beyond its evaluation: its CPU and wall and
Redis's CPU per job, for 1-chromosome jobs of 2 steps (RQ's bookkeeping, the result's push);
decoding a 50-chromosome job; and computing a paper-size generation's moving-obstacle
trajectory.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
COSTS = REPO / "benchmarks" / "scaling_costs.json"
PY = "python"  # as the commands are written in the JSON

# File stem in DIR -> the command that writes it (the repeat number is appended to the stem).
COMMANDS = {
    "eval": "umevo bench evaluate --json",
    "cc_sqlite": "python benchmarks/coordinator_cost.py --json --generations 60 --repeats 3",
    "cc20_sqlite": "python benchmarks/coordinator_cost.py --json --generations 40 --repeats 3 "
    "--jobs 20",
    "cc_pg": "python benchmarks/coordinator_cost.py --json --generations 60 --repeats 3 "
    "--database-url PG",
    "cc20_pg": "python benchmarks/coordinator_cost.py --json --generations 40 --repeats 3 "
    "--jobs 20 --database-url PG",
    "so_w1": "python benchmarks/service_overhead.py --json --workers 1",
    "so_w2": "python benchmarks/service_overhead.py --json --workers 2",
    "so_w2_b10": "python benchmarks/service_overhead.py --json --workers 2 --batch-size 10",
    "so_pg_w2": "python benchmarks/service_overhead.py --json --workers 2 --database-url PG",
    "rq": "python benchmarks/scaling_costs.py rq",
}
WORKLOADS = ("early-ga", "evolved")
# Two-worker efficiencies measured by an earlier session on the same machine when it was less
# loaded (quoted in issue 13's service-overhead analysis, not re-measured here).
QUOTED = [
    {
        "workers": 2,
        "batch_size": None,
        "database": "sqlite",
        "workload": workload,
        "efficiency": efficiency,
        "efficiency_runs": [efficiency],
        "quoted": "issue 13's service-overhead analysis (previous session), "
        "python benchmarks/service_overhead.py --workers 2",
    }
    for workload, efficiency in (("evolved", 0.85), ("early-ga", 0.64))
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    measure = sub.add_parser("measure", help="run every benchmark into DIR, then assemble")
    measure.add_argument("dir", type=Path)
    measure.add_argument("--repeats", type=int, default=3)
    measure.add_argument("--database-url", help="a Postgres URL (its figures are left out without)")
    assemble_ = sub.add_parser("assemble", help="assemble DIR's benchmark outputs")
    assemble_.add_argument("dir", type=Path)
    redis = sub.add_parser("rq", help="RQ, Redis and worker micro-figures (JSON)")
    for p in (measure, assemble_):
        p.add_argument("--out", type=Path, default=COSTS, help=f"default {COSTS.name}")
    for p in (measure, redis):
        p.add_argument(
            "--redis-url",
            default=os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0"),
        )
    args = parser.parse_args()
    if args.command == "rq":
        print(json.dumps(rq_costs(args.redis_url)))
        return 0
    if args.command == "measure":
        run_all(args.dir, args.repeats, args.redis_url, args.database_url)
    if not args.dir.is_dir():
        parser.error(f"{args.dir} is not a directory of benchmark outputs; run `measure` first")
    costs = assemble(args.dir)
    args.out.write_text(json.dumps(costs, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


def run_all(out: Path, repeats: int, redis_url: str, database_url: str | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    env = os.environ | {"PYTHONPATH": str(REPO), "UMEVO_TEST_REDIS_URL": redis_url}
    for stem, command in COMMANDS.items():
        if "PG" in command and database_url is None:
            continue
        words = command.replace("PG", database_url or "").split()
        if words[0] == "umevo":
            words = [sys.executable, "-m", "server.cli.main", *words[1:]]
        else:
            words[0] = sys.executable
        if stem.startswith("so_"):
            words += ["--redis-url", redis_url]
        if stem == "rq":
            words += ["--redis-url", redis_url]
        for k in range(1, repeats + 1):
            print(f"{stem} {k}/{repeats}: {command}", flush=True)
            done = subprocess.run(words, cwd=REPO, env=env, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{command} failed:\n{done.stderr[-2000:]}")
            (out / f"{stem}_{k}.json").write_text(done.stdout)


def rq_costs(redis_url: str, jobs: int = 200) -> dict[str, Any]:
    """PING round trip; coordinator wall and Redis CPU per `RQExecutor.submit`; a worker's
    cost per job beyond evaluating; decoding a job; a generation's trajectory."""
    import numpy as np

    from core.evaluation.evaluate import prepare
    from core.evaluation.organiser import genome_layout
    from core.spec import ExperimentSpec
    from server.execution.messages import EvaluationJob
    from server.execution.rq_executor import RQExecutor
    from worker.jobs import warm_up
    from worker.worker import UmevoWorker

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 2000}})
    n_genes = genome_layout(spec.organiser).n_genes
    rng = np.random.default_rng(1)
    queue = f"umevo-scaling-{uuid.uuid4().hex[:8]}"
    figures: dict[str, Any] = {"benchmark": "scaling_redis"}
    with RQExecutor(redis_url, queue=queue, results_key=f"umevo:results:{queue}") as executor:
        redis = executor.connection
        pings = []
        for _ in range(2000):
            t0 = time.perf_counter()
            redis.ping()
            pings.append(time.perf_counter() - t0)
        figures["ping_rtt_ms"] = 1000 * statistics.median(pings)
        for size in (50, 1):
            built = [
                EvaluationJob.build(
                    experiment_id=f"scaling-{queue}",
                    generation=1,
                    batch=b,
                    first_index=b * size,
                    attempt=1,
                    spec=spec,
                    generation_seed=7,
                    chromosomes=rng.uniform(-1, 1, (size, n_genes)),
                )
                for b in range(jobs)
            ]
            cpu0 = _redis_cpu_s(redis)
            wall: list[float] = []
            for job in built:
                t0 = time.perf_counter()
                executor.submit(job)
                wall.append(time.perf_counter() - t0)
            redis_cpu = _redis_cpu_s(redis) - cpu0
            figures[f"submit_{size}"] = {
                "chromosomes": size,
                "coordinator_wall_ms_p50": 1000 * statistics.median(wall),
                "redis_cpu_ms_per_job": 1000 * redis_cpu / jobs,
            }
            if size == 50:
                t0 = time.process_time()
                for job in built[:50]:
                    EvaluationJob.model_validate(job.to_json_dict())
                figures["decode_cpu_ms/50"] = 1000 * (time.process_time() - t0) / 50
            executor.queue.empty()
        # A real worker's cost per job beyond its evaluation: tiny jobs, timed in burst.
        tiny = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 2}})
        for b in range(jobs):
            executor.submit(
                EvaluationJob.build(
                    experiment_id=f"scaling-{queue}",
                    generation=2,
                    batch=b,
                    first_index=b,
                    attempt=1,
                    spec=tiny,
                    generation_seed=7,
                    chromosomes=rng.uniform(-1, 1, (1, n_genes)),
                )
            )
        warm_up()
        worker = UmevoWorker([queue], connection=redis, name=f"{queue}-worker")
        cpu0, wall0, redis0 = time.process_time(), time.perf_counter(), _redis_cpu_s(redis)
        worker.work(burst=True, logging_level="WARNING")
        figures["worker_per_job"] = {
            "cpu_ms": 1000 * (time.process_time() - cpu0) / jobs,
            "wall_ms": 1000 * (time.perf_counter() - wall0) / jobs,
            "redis_cpu_ms": 1000 * (_redis_cpu_s(redis) - redis0) / jobs,
        }
        paper = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 2000}})
        t0 = time.process_time()
        for seed in range(100, 120):
            prepare(paper, seed)
        figures["trajectory_cpu_ms"] = 1000 * (time.process_time() - t0) / 20
        for key in redis.scan_iter("rq:*"):  # only this queue's: their names carry it
            if queue in key.decode():
                redis.delete(key)
        redis.delete(f"umevo:results:{queue}")
        redis.srem("rq:queues", executor.queue.key)
        redis.srem("rq:workers", f"rq:worker:{queue}-worker")
    return figures


def _redis_cpu_s(redis: Any) -> float:
    info = redis.info("cpu")
    return float(info["used_cpu_sys"]) + float(info["used_cpu_user"])


# -- assembling ------------------------------------------------------------------------------


def assemble(out: Path) -> dict[str, Any]:
    raw = {stem: _runs(out, stem) for stem in COMMANDS}
    figures: dict[str, Any] = {}

    def figure(name: str, stem: str, values: list[float], unit: str, note: str) -> None:
        if not values:
            return
        figures[name] = {
            "value": statistics.median(values),
            "unit": unit,
            "runs": [round(v, 4) for v in values],
            "command": COMMANDS[stem],
            "date": _date(out, stem),
            "note": note,
        }

    figure(
        "evaluate_robot_steps_per_s",
        "eval",
        [r["robot_steps_per_s"] for r in raw["eval"]],
        "robot-steps/s on one core",
        "a paper-size generation (100 x 5 x 2000) with the organiser in the loop",
    )
    for workload in WORKLOADS:
        windows = [r["workloads"][workload] for stem in ("so_w1", "so_w2") for r in raw[stem]]
        figure(
            f"serial_s_per_generation/{workload}",
            "so_w2",
            [w["serial_s_per_generation"] for w in windows],
            "s",
            "the window's generations evaluated in one process (CPU time), all runs of "
            "so_w1 and so_w2",
        )
        figure(
            f"individual_work_cv/{workload}",
            "so_w2",
            [w["individual_work_cv"] for w in windows if "individual_work_cv" in w],
            "coefficient of variation",
            "the spread of the individuals' robot-steps within a generation",
        )
    jobs_windows = [
        w for stem in ("so_w1", "so_w2") for r in raw[stem] for w in r["workloads"].values()
    ]
    figure(
        "worker_cpu_beyond_serial_ms_per_job",
        "so_w2",
        [w["worker_cpu_beyond_serial_ms_per_job"] for w in jobs_windows],
        "ms",
        "workers' CPU beyond the serial evaluation, per job (decoding, RQ bookkeeping, "
        "the trajectory, encoding the result); both workloads, 1 and 2 workers. Not used by "
        "the model: on a busy machine the serial CPU time moves with the load, so this "
        "difference is noise (it even comes out negative); worker_cpu_ms_per_job is used",
    )
    figure(
        "redis_cpu_ms_per_job",
        "so_w2",
        [
            w["cores_ms_per_generation"]["redis"] / w["jobs_per_generation"]
            for w in jobs_windows
            if "cores_ms_per_generation" in w
        ],
        "ms",
        "Redis's CPU per job over the whole run: submission, the worker's dequeue and "
        "bookkeeping, the result's push and pop, idle workers' heartbeats",
    )
    rq = raw["rq"]
    figure("ping_rtt_ms", "rq", [r["ping_rtt_ms"] for r in rq], "ms", "redis-py PING, median")
    figure(
        "decode_cpu_ms/50",
        "rq",
        [r["decode_cpu_ms/50"] for r in rq],
        "ms",
        "EvaluationJob.model_validate of a 50-chromosome job's JSON",
    )
    figure(
        "trajectory_cpu_ms",
        "rq",
        [r["trajectory_cpu_ms"] for r in rq],
        "ms",
        "a paper-size generation's moving-obstacle trajectory (prepare)",
    )
    for key, note in (
        ("cpu_ms", "a UmevoWorker's CPU per 1-chromosome, 2-step job (burst, in-process)"),
        ("wall_ms", "a UmevoWorker's wall per 1-chromosome, 2-step job (burst, in-process)"),
        ("redis_cpu_ms", "Redis CPU per job a UmevoWorker runs (dequeue to result push)"),
    ):
        figure(f"worker_{key}_per_job", "rq", [r["worker_per_job"][key] for r in rq], "ms", note)
    for size in (50, 1):
        rows = [r[f"submit_{size}"] for r in rq]
        figure(
            f"submit_wall_ms/{size}",
            "rq",
            [r["coordinator_wall_ms_p50"] for r in rows],
            "ms",
            f"RQExecutor.submit of a {size}-chromosome job, coordinator wall (median)",
        )
        figure(
            f"submit_redis_cpu_ms/{size}",
            "rq",
            [r["redis_cpu_ms_per_job"] for r in rows],
            "ms",
            f"Redis CPU per submitted {size}-chromosome job",
        )
    for db in ("sqlite", "pg"):
        for jobs, stem in ((2, f"cc_{db}"), (20, f"cc20_{db}")):
            runs = raw[stem]
            figure(
                f"coordinator_cpu_ms_per_generation/{db}/{jobs}",
                stem,
                [r["cpu_ms_per_generation"] for r in runs],
                "ms",
                f"coordinator CPU per generation, {jobs} jobs, no Redis (best of 3 per run)",
            )
            figure(
                f"coordinator_wall_ms_per_generation/{db}/{jobs}",
                stem,
                [r["wall_ms_per_generation"] for r in runs],
                "ms",
                f"coordinator wall per generation, {jobs} jobs (with the database server's "
                "time for Postgres)",
            )
            for call in ("record_results", "complete_and_start_generation"):
                figure(
                    f"storage_ms/{db}/{jobs}/{call}",
                    stem,
                    [r["storage_per_generation"][call]["p50_ms"] for r in runs],
                    "ms",
                    f"p50 wall of one {call} call",
                )
        looks = [
            sum(
                r["storage_per_generation"][c]["p50_ms"]
                for c in ("get_experiment", "get_generation", "pending_or_expired_tasks")
                if c in r["storage_per_generation"]
            )
            for r in raw[f"cc_{db}"]
        ]
        figure(
            f"look_ms/{db}",
            f"cc_{db}",
            looks,
            "ms",
            "one periodic look at a running experiment (get_experiment, get_generation, "
            "pending_or_expired_tasks; p50 walls)",
        )
    measured = []
    for stem, workers, batch, db in (
        ("so_w1", 1, None, "sqlite"),
        ("so_w2", 2, None, "sqlite"),
        ("so_w2_b10", 2, 10, "sqlite"),
        ("so_pg_w2", 2, None, "pg"),
    ):
        for workload in WORKLOADS:
            windows = [r["workloads"][workload] for r in raw[stem]]
            if not windows:
                continue
            measured.append(
                {
                    "workers": workers,
                    "batch_size": batch,
                    "database": db,
                    "workload": workload,
                    "efficiency": statistics.median(w["parallel_efficiency"] for w in windows),
                    "efficiency_runs": [round(w["parallel_efficiency"], 4) for w in windows],
                    "efficiency_of_available_cores": statistics.median(
                        w.get("parallel_efficiency_of_available_cores", math.nan) for w in windows
                    ),
                    "efficiency_median_generation": statistics.median(
                        w["parallel_efficiency_median_generation"] for w in windows
                    ),
                    "between_generations_ms": statistics.median(
                        w["between_generations_ms_mean"] for w in windows
                    ),
                    "command": COMMANDS[stem],
                    "date": _date(out, stem),
                }
            )
    return {
        "about": "Costs measured on this project's benchmarks, read by "
        "benchmarks/scaling_model.py; re-measure with `python benchmarks/scaling_costs.py "
        "measure DIR --database-url postgresql+psycopg://...`. Each value is the median of "
        "its runs. PG in a command is the Postgres URL.",
        "machine": f"{os.cpu_count()} cores, shared with other work while measured",
        "figures": figures,
        "measured_efficiency": measured,
        "quoted_efficiency": QUOTED,
    }


def _runs(out: Path, stem: str) -> list[dict[str, Any]]:
    runs = []
    for path in sorted(out.glob(f"{stem}_[0-9]*.json")):
        text = path.read_text().strip()
        if text:
            runs.append(json.loads(text))
    return runs


def _date(out: Path, stem: str) -> str:
    times = [p.stat().st_mtime for p in out.glob(f"{stem}_[0-9]*.json")]
    if not times:
        return ""
    return datetime.fromtimestamp(max(times), UTC).strftime("%Y-%m-%d %H:%M UTC")


if __name__ == "__main__":
    sys.exit(main())
