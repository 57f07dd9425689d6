"""`scaling_costs.py assemble`: the benchmark outputs in a directory (one file per command of
`COMMANDS` and repeat) made into `benchmarks/scaling_costs.json`'s figures, each the median
of its runs with every run's value, its command and the date of its files."""

from __future__ import annotations

import json
import math
import os
import statistics
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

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
    "dbcap": "python benchmarks/emulated_database.py capacity --database-url PG",
    "verify": "python benchmarks/coordinator_cost.py --json --verify --generations 20 --repeats 1",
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
        "re_evaluation_share_of_evaluation",
        "verify",
        [r["re_evaluation_share_of_evaluation"] for r in raw["verify"]],
        "share",
        "the coordinator's thread CPU re-evaluating results to verify them (would-be bests so "
        "far and spot checks, claimed worker names) over the workers' evaluation CPU, early GA "
        "(the with-and-without difference, verification_cpu_ms_per_generation, is noisier)",
    )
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
    cap = raw["dbcap"]
    for name, key, unit, note in (
        (
            "db_transaction_s",
            "transaction_s",
            "s",
            "Postgres's time per committed transaction "
            "at saturation (4 connections; 1 / its transactions per second)",
        ),
        (
            "db_byte_s",
            "byte_s",
            "s",
            "Postgres's time per byte written at saturation "
            "(1 / its bytes per second), from 200-byte and 20 kB transactions",
        ),
    ):
        figure(name, "dbcap", [r[key] for r in cap], unit, note)
    for name, key, unit, note in (
        (
            "db_bytes_per_individual",
            "bytes_per_individual",
            "bytes",
            "a paper-size run's "
            "growth of Postgres per evaluated individual (10 generations, batches of 10)",
        ),
        (
            "db_result_bytes_per_chromosome",
            "result_bytes_per_chromosome",
            "bytes",
            "of which a result's transaction, per chromosome (result_chunks, evaluation_tasks)",
        ),
        (
            "db_boundary_bytes",
            "boundary_bytes",
            "bytes",
            "and a boundary's transaction (the population, the generation, the GA state)",
        ),
    ):
        figure(name, "dbcap", [r["written"][key] for r in cap], unit, note)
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
