"""Predicted parallel efficiency of umevo on many machines, from measured costs.

    python benchmarks/scaling_model.py [--json] [--costs benchmarks/scaling_costs.json]
        [--figure docs/figures/scaling.png] [--quick]

Runs the discrete-event model of `scaling_sim.py` on the costs in `scaling_costs.json`
(written by `scaling_costs.py` from the project's benchmarks): first on the measured one- and
two-worker points (validation), then for W = 1 ... 256 workers on one paper-size experiment
(population 100 x 5 copies x 2000 steps) and on a study of 50 such experiments at once, on
SQLite and on Postgres, and with the remedies (more coordinators, larger batches). Prints the
table (or one JSON object) and writes the figure. `--quick` runs fewer generations and
workers (a smoke run, not for figures). See docs/SCALING.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.scaling_sim import Costs, Scenario, simulate  # noqa: E402

COSTS = REPO / "benchmarks" / "scaling_costs.json"
FIGURE = REPO / "docs" / "figures" / "scaling.png"
WORKERS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
# Redis round trips a worker makes per job: the blocking pop, the job's hash, the start and the
# finish transactions (`worker.lifecycle`; tests/worker/test_lifecycle.py counts them).
ROUND_TRIPS = 4
STUDY = 50
# The documented multi-coordinator setup (docs/SCALING.md): C `umevo coordinator` processes
# on one Postgres, each with UMEVO_COORDINATOR_MAX_EXPERIMENTS = ceil(E / C).
SEVERAL = 10
LETTERS = {
    "coordinator": "C",
    "database": "D",
    "redis": "R",
    "generation barrier": "B",
    "workers (compute)": "W",
}


@dataclass(frozen=True)
class Case:
    """A predicted curve: efficiency against the number of workers."""

    name: str
    database: str  # "sqlite" or "pg"
    experiments: int = 1
    coordinators: int = 1
    batch_size: int | None = None
    # The coordinator's default: batches sized by the experiment's share of the workers.
    share_workers: bool = True
    workload: str = "evolved"
    group: str = "baseline"  # "baseline" or "remedy"
    # The coordinator's time: "cpu" (its own CPU; storage in-process) or "wall" (the
    # database server's time included, as measured). None: cpu on SQLite, wall on Postgres.
    basis: str | None = None
    # What-if, to see where the loss is: "even" batches (no spread of individuals' times),
    # or a "free coordinator" (none of its measured costs; the trajectory stays).
    ablate: str | None = None
    storage_look_every: int | None = None  # None: the coordinator's 4 (a look every 1 s)


CASES = (
    Case("one experiment, SQLite", "sqlite"),
    Case("one experiment, SQLite, early GA", "sqlite", workload="early-ga"),
    Case("one experiment, SQLite, even batches", "sqlite", ablate="even", group="what-if"),
    Case(
        "one experiment, SQLite, early GA, even batches",
        "sqlite",
        workload="early-ga",
        ablate="even",
        group="what-if",
    ),
    Case("one experiment, SQLite, free coordinator", "sqlite", ablate="free", group="what-if"),
    Case("one experiment, Postgres", "pg"),
    Case("one experiment, Postgres, CPU only", "pg", basis="cpu"),
    Case("study of 50, SQLite", "sqlite", STUDY),
    Case("study of 50, Postgres", "pg", STUDY),
    Case("study of 50, Postgres, CPU only", "pg", STUDY, basis="cpu"),
    Case("study of 50, Postgres, several coordinators", "pg", STUDY, coordinators=SEVERAL),
    Case("study, SQLite, batch 50", "sqlite", STUDY, batch_size=50, group="remedy"),
    Case("study, SQLite, 4 coordinators", "sqlite", STUDY, coordinators=4, group="remedy"),
    Case(
        "study, SQLite, 4 coord., batch 50",
        "sqlite",
        STUDY,
        coordinators=4,
        batch_size=50,
        group="remedy",
    ),
    Case(
        "study, SQLite, 8 coord., batch 50",
        "sqlite",
        STUDY,
        coordinators=8,
        batch_size=50,
        group="remedy",
    ),
    Case(
        "study, Postgres CPU only, 8 coord., batch 50",
        "pg",
        STUDY,
        coordinators=8,
        batch_size=50,
        basis="cpu",
        group="remedy",
    ),
    Case(
        "study, SQLite, batch 50, looks every 2 s*",
        "sqlite",
        STUDY,
        batch_size=50,
        storage_look_every=8,
        group="remedy",
    ),
    Case("study, Postgres, 2 coordinators", "pg", STUDY, coordinators=2, group="remedy"),
    Case("study, Postgres, 4 coordinators", "pg", STUDY, coordinators=4, group="remedy"),
    Case(
        "study, Postgres, 4 coord., batch 50",
        "pg",
        STUDY,
        coordinators=4,
        batch_size=50,
        group="remedy",
    ),
)


def value(data: dict[str, Any], name: str) -> float:
    try:
        return float(data["figures"][name]["value"])
    except KeyError:
        raise SystemExit(
            f"{name!r} is missing from the costs file; re-measure with "
            "`python benchmarks/scaling_costs.py measure DIR --database-url ...`"
        ) from None


def costs_for(
    data: dict[str, Any], database: str, workload: str, basis: str | None = None
) -> Costs:
    """The model's costs for one database and workload, in seconds.

    The coordinator's costs per generation A and per job B come from coordinator_cost.py at
    2 and 20 jobs per generation (cost = A + B x jobs): by default on SQLite (in the
    coordinator's process) its CPU; on Postgres its wall time, which holds the database
    server's time (on a shared machine, with the server waiting for a core too:
    pessimistic); ``basis="cpu"`` on Postgres: the coordinator's CPU only, as if the server
    answered at once (optimistic).
    """
    ms = 1e-3
    basis = basis or ("cpu" if database == "sqlite" else "wall")
    c2 = value(data, f"coordinator_{basis}_ms_per_generation/{database}/2")
    c20 = value(data, f"coordinator_{basis}_ms_per_generation/{database}/20")
    per_job = max(0.0, (c20 - c2) / 18)
    per_generation = max(0.0, c2 - 2 * per_job)
    wall2 = value(data, f"coordinator_wall_ms_per_generation/{database}/2")
    writes = 2 * value(data, f"storage_ms/{database}/2/record_results") + value(
        data, f"storage_ms/{database}/2/complete_and_start_generation"
    )
    # Storage walls inside the coordinator's process scale to its CPU basis (SQLite).
    to_basis = c2 / wall2 if basis == "cpu" else 1.0
    submit_1, submit_50 = value(data, "submit_wall_ms/1"), value(data, "submit_wall_ms/50")
    redis_1, redis_50 = value(data, "submit_redis_cpu_ms/1"), value(data, "submit_redis_cpu_ms/50")
    costs = Costs(
        evaluation_s=value(data, f"serial_s_per_generation/{workload}"),
        individual_cv=value(data, f"individual_work_cv/{workload}"),
        worker_s=(value(data, "worker_cpu_ms_per_job") + ROUND_TRIPS * value(data, "ping_rtt_ms"))
        * ms,
        worker_s_per_chromosome=value(data, "decode_cpu_ms/50") / 50 * ms,
        trajectory_s=value(data, "trajectory_cpu_ms") * ms,
        worker_redis_s=value(data, "worker_redis_cpu_ms_per_job") * ms,
        submit_s=submit_1 * ms,
        submit_s_per_chromosome=max(0.0, submit_50 - submit_1) / 49 * ms,
        submit_redis_s=redis_1 * ms,
        submit_redis_s_per_chromosome=max(0.0, redis_50 - redis_1) / 49 * ms,
        boundary_s=per_generation * ms,
        result_s=per_job * ms,
        verify_share=value(data, "re_evaluation_share_of_evaluation"),
        look_s=value(data, f"look_ms/{database}") * to_basis * ms,
        write_share=min(1.0, writes / wall2),
        single_writer=database == "sqlite",
    )
    return costs.scaled(**database_capacity(data)) if database == "pg" else costs


def database_capacity(data: dict[str, Any]) -> dict[str, float]:
    """Postgres as a resource that saturates (`scaling_sim.Costs.db_transaction_s`): its
    measured time per committed transaction and per byte at saturation, and the bytes a
    result (per chromosome) and a boundary write (`emulated_database.py capacity`). None
    measured: the server never saturates."""
    if "db_transaction_s" not in data["figures"]:
        return {}
    return {
        "db_transaction_s": value(data, "db_transaction_s"),
        "db_byte_s": value(data, "db_byte_s"),
        "result_bytes_per_chromosome": value(data, "db_result_bytes_per_chromosome"),
        "boundary_bytes": value(data, "db_boundary_bytes"),
    }


def validate(data: dict[str, Any], generations: int) -> list[dict[str, Any]]:
    """The model on each measured point, beside what was measured."""
    rows = []
    for point in data["measured_efficiency"] + data.get("quoted_efficiency", []):
        costs = costs_for(data, point["database"], point["workload"])
        scenario = Scenario(
            workers=point["workers"], batch_size=point["batch_size"], generations=generations
        )
        outcome = simulate(costs, scenario)
        rows.append(
            point
            | {
                "model_efficiency": outcome.efficiency,
                "model_cpu_efficiency": outcome.cpu_efficiency,
            }
        )
    return rows


def predict(
    data: dict[str, Any], cases: tuple[Case, ...], workers: tuple[int, ...], generations: int
) -> list[dict[str, Any]]:
    rows = []
    for case in cases:
        costs = costs_for(data, case.database, case.workload, case.basis)
        if case.ablate == "even":
            costs = costs.scaled(individual_cv=0.0)
        elif case.ablate == "free":
            costs = costs.scaled(
                boundary_s=0.0,
                result_s=0.0,
                look_s=0.0,
                check_s=0.0,
                submit_s=0.0,
                submit_s_per_chromosome=0.0,
                submit_redis_s=0.0,
                submit_redis_s_per_chromosome=0.0,
            )
        if case.storage_look_every is not None:
            costs = costs.scaled(storage_look_every=case.storage_look_every)
        for w in workers:
            scenario = Scenario(
                workers=w,
                experiments=case.experiments,
                coordinators=case.coordinators,
                batch_size=case.batch_size,
                share_workers=case.share_workers,
                generations=generations if case.experiments == 1 else max(3, generations // 3),
            )
            outcome = simulate(costs, scenario)
            rows.append({"case": case.name, "group": case.group, "workers": w} | outcome.as_dict())
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--costs", type=Path, default=COSTS)
    parser.add_argument("--figure", type=Path, default=FIGURE)
    parser.add_argument("--quick", action="store_true", help="a smoke run: fewer of everything")
    args = parser.parse_args()
    if not args.costs.is_file():
        parser.error(f"no costs file at {args.costs}; write one with benchmarks/scaling_costs.py")
    data = json.loads(args.costs.read_text())
    generations = 4 if args.quick else 12
    workers = (1, 2, 16) if args.quick else WORKERS
    started = time.perf_counter()
    checks = validate(data, generations)
    rows = predict(data, CASES, workers, generations)
    figures = {
        "benchmark": "scaling_model",
        "costs": str(args.costs),
        "validation": checks,
        "predictions": rows,
        "model_s": time.perf_counter() - started,
    }
    if not args.quick:
        from benchmarks.scaling_plot import plot

        plot(checks, rows, CASES, args.figure)
        figures["figure"] = str(
            args.figure.relative_to(REPO) if args.figure.is_relative_to(REPO) else args.figure
        )
    if args.json:
        print(json.dumps(figures))
    else:
        print_report(figures, workers)
    return 0


def print_report(figures: dict[str, Any], workers: tuple[int, ...]) -> None:
    print("validation: measured (median of runs) against the model")
    print(
        f"  {'point':34s} {'measured':>8s} {'model':>6s}   {'avail. cores':>12s} {'model CPU':>9s}"
    )
    for row in figures["validation"]:
        batch = "auto" if row["batch_size"] is None else row["batch_size"]
        label = f"W={row['workers']} batch {batch} {row['database']} {row['workload']}"
        quoted = "quoted" in row
        available = row.get("efficiency_of_available_cores")
        print(
            f"  {label:34s} {row['efficiency']:8.3f} {row['model_efficiency']:6.3f}   "
            + (
                "(quoted: a quieter machine)"
                if quoted
                else f"{available:12.3f} {row['model_cpu_efficiency']:9.3f}"
            )
        )
    print(
        "\npredicted parallel efficiency; under each, what limits it: C coordinator, "
        "D SQLite's write lock, R Redis\n  (each busy >= 85 % of the time), B generation "
        "barrier (workers idle), W workers computing"
    )
    print(f"  {'case':46s} " + " ".join(f"{w:>5d}" for w in workers))
    by_case: dict[str, list[dict[str, Any]]] = {}
    for row in figures["predictions"]:
        by_case.setdefault(row["case"], []).append(row)
    for name, rows in by_case.items():
        print(f"  {name:46s} " + " ".join(f"{r['efficiency']:5.2f}" for r in rows))
        print(f"  {'':46s} " + " ".join(f"{LETTERS[r['bottleneck']]:>5s}" for r in rows))
    if "figure" in figures:
        print(f"\nfigure: {figures['figure']} ({figures['model_s']:.0f} s of modelling)")


if __name__ == "__main__":
    sys.exit(main())
