"""The scaling model (`benchmarks/scaling_sim.py`, `scaling_model.py`) keeps the properties
any model of the dispatch loop must have, on tiny configurations (no timing is judged)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.scaling_model import COSTS, costs_for
from benchmarks.scaling_sim import Costs, Scenario, simulate

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "scaling_model.py"

# Even batches, no checks costed, no trajectory: every cost is a plain sum.
EXACT = Costs(
    evaluation_s=0.2,
    individual_cv=0.0,
    population=20,
    worker_s=0.004,
    worker_s_per_chromosome=0.0001,
    trajectory_s=0.0,
    worker_redis_s=0.001,
    submit_s=0.001,
    submit_s_per_chromosome=0.00002,
    submit_redis_s=0.0002,
    boundary_s=0.01,
    result_s=0.003,
    look_s=0.0,
)


def test_one_worker_efficiency_is_the_ratio_of_evaluation_to_the_measured_costs() -> None:
    c = EXACT
    n = c.population
    per_generation = (
        c.boundary_s
        + c.submit_s
        + n * c.submit_s_per_chromosome
        + c.worker_redis_s
        + c.worker_s
        + n * c.worker_s_per_chromosome
        + c.evaluation_s
        + c.result_s
    )
    outcome = simulate(c, Scenario(workers=1, generations=5))
    assert outcome.efficiency == pytest.approx(c.evaluation_s / per_generation, rel=1e-6)
    assert outcome.jobs_per_generation == 1


def test_efficiency_never_exceeds_one_whatever_the_workers_experiments_or_spread() -> None:
    for cv in (0.0, 0.9):
        costs = EXACT.scaled(individual_cv=cv, look_s=0.002, trajectory_s=0.002)
        for workers in (1, 2, 3, 8, 32):
            for experiments in (1, 3):
                outcome = simulate(
                    costs, Scenario(workers=workers, experiments=experiments, generations=4)
                )
                assert 0 < outcome.efficiency <= 1
                assert 0 < outcome.cpu_efficiency <= 1
                assert all(0 <= u <= 1 + 1e-9 for u in outcome.utilisation.values())


def test_more_workers_never_lower_a_compute_bound_runs_throughput_below_one_worker() -> None:
    costs = EXACT.scaled(evaluation_s=2.0, individual_cv=0.5)
    one = simulate(costs, Scenario(workers=1, generations=4)).generations_per_s
    for workers in (2, 4, 8, 20):
        outcome = simulate(costs, Scenario(workers=workers, generations=4))
        assert outcome.generations_per_s >= one
    even = costs.scaled(individual_cv=0.0)
    assert simulate(even, Scenario(workers=4, generations=4)).bottleneck == "workers (compute)"


def test_a_saturated_coordinator_caps_throughput_at_one_over_its_time_per_job() -> None:
    costs = EXACT.scaled(evaluation_s=0.002, result_s=0.05, boundary_s=0.0, submit_s=0.0)
    costs = costs.scaled(submit_s_per_chromosome=0.0, submit_redis_s=0.0)
    outcome = simulate(costs, Scenario(workers=10, experiments=4, batch_size=1, generations=3))
    jobs_per_s = outcome.generations_per_s * outcome.jobs_per_generation
    assert jobs_per_s <= 1 / costs.result_s * 1.001
    assert jobs_per_s >= 0.9 / costs.result_s
    assert outcome.bottleneck == "coordinator"


def test_one_worker_pays_the_coordinators_verification_as_its_share_of_the_evaluation() -> None:
    share = 0.2
    plain = simulate(EXACT, Scenario(workers=1, generations=5))
    verified = simulate(EXACT.scaled(verify_share=share), Scenario(workers=1, generations=5))
    per_generation = EXACT.evaluation_s / plain.efficiency
    assert EXACT.evaluation_s / verified.efficiency == pytest.approx(
        per_generation + share * EXACT.evaluation_s, rel=1e-6
    )


def test_verification_caps_a_saturated_coordinator_at_its_share_of_the_workers_evaluation() -> None:
    costs = EXACT.scaled(result_s=0.0, boundary_s=0.0, submit_s=0.0, verify_share=0.1)
    costs = costs.scaled(submit_s_per_chromosome=0.0, submit_redis_s=0.0)
    outcome = simulate(costs, Scenario(workers=40, experiments=40, generations=3))
    # one coordinator verifies a tenth of every evaluation: at most ten workers' worth
    assert outcome.efficiency * 40 <= 1 / costs.verify_share * 1.01
    assert outcome.bottleneck == "coordinator"


def test_a_second_coordinator_doubles_a_saturated_study_on_postgres_but_not_behind_one_writer() -> (
    None
):
    saturated = EXACT.scaled(evaluation_s=0.002, result_s=0.02, write_share=1.0)
    study = Scenario(workers=16, experiments=4, batch_size=2, generations=8)
    two = Scenario(workers=16, experiments=4, batch_size=2, generations=8, coordinators=2)
    postgres = saturated.scaled(single_writer=False)
    one_pg = simulate(postgres, study).generations_per_s
    assert simulate(postgres, two).generations_per_s >= 1.7 * one_pg  # window edges: not 2
    one_sqlite = simulate(saturated, study).generations_per_s
    assert simulate(saturated, two).generations_per_s <= 1.1 * one_sqlite
    assert simulate(saturated, two).bottleneck == "database"


def test_uneven_batches_make_a_generation_wait_for_its_slowest() -> None:
    even = simulate(EXACT, Scenario(workers=4, generations=8)).efficiency
    uneven = simulate(EXACT.scaled(individual_cv=0.9), Scenario(workers=4, generations=8))
    assert uneven.efficiency < even
    # One worker has no barrier to wait at: the spread costs it nothing.
    single = simulate(EXACT.scaled(individual_cv=0.9), Scenario(workers=1, generations=8))
    assert single.efficiency == pytest.approx(
        simulate(EXACT, Scenario(workers=1, generations=8)).efficiency, rel=0.02
    )


# Only one cost at a time: what it costs, and where it lands, is then exact.
BARE = EXACT.scaled(
    population=4,
    worker_s=0.0,
    worker_s_per_chromosome=0.0,
    worker_redis_s=0.0,
    submit_s=0.0,
    submit_s_per_chromosome=0.0,
    submit_redis_s=0.0,
    boundary_s=0.0,
    result_s=0.0,
)


@pytest.mark.parametrize("every", [1, 2, 4, 8])
def test_a_check_reads_storage_once_every_storage_look_every_checks(every: int) -> None:
    # A 10.1 s generation is checked 0.25, 0.5, ... 10.0 s after its boundary: 40 checks,
    # of which 40 / every read storage (look_s) and the rest only ask for lost jobs (check_s).
    costs = BARE.scaled(evaluation_s=10.1, look_s=0.01, check_s=0.001, storage_look_every=every)
    outcome = simulate(costs, Scenario(workers=1, generations=4))
    looks = 40 // every
    per_generation = looks * costs.look_s + (40 - looks) * costs.check_s
    assert outcome.utilisation["coordinator"] == pytest.approx(per_generation / 10.1, rel=1e-9)


def test_a_generation_shorter_than_the_check_interval_is_never_checked() -> None:
    # Each boundary puts the experiment's next check check_interval_s off.
    costs = BARE.scaled(evaluation_s=0.2, look_s=0.01, check_s=0.001)
    outcome = simulate(costs, Scenario(workers=1, generations=6))
    assert outcome.utilisation["coordinator"] == 0.0


def test_a_generation_of_several_jobs_has_its_trajectory_computed_once_by_the_coordinator() -> None:
    costs = BARE.scaled(evaluation_s=1.0, trajectory_s=0.1)
    # Two jobs: the coordinator computes it before submitting the first, no worker does.
    two = simulate(costs, Scenario(workers=2, generations=5))
    assert two.jobs_per_generation == 2
    assert two.utilisation["coordinator"] == pytest.approx(0.1 / 0.6, rel=1e-9)
    assert two.utilisation["workers"] == pytest.approx(two.efficiency, rel=1e-9)
    # One job: its worker computes it, ahead of the next generation while it waits for it.
    one = simulate(costs, Scenario(workers=1, generations=5))
    assert one.utilisation["coordinator"] == 0.0
    assert one.efficiency == pytest.approx(1.0 / 1.1, rel=1e-9)
    assert one.utilisation["workers"] == pytest.approx(1.0, rel=1e-9)


def test_batches_follow_the_services_split_or_the_configured_size() -> None:
    assert Scenario(workers=3).batch(100) == 34  # ceil(population / workers)
    assert Scenario(workers=256).batch(100) == 1
    assert Scenario(workers=8, batch_size=50).batch(100) == 50
    assert Scenario(workers=100, experiments=50, share_workers=True).batch(100) == 50


def test_the_committed_costs_give_a_model_every_figure_it_needs() -> None:
    data = json.loads(COSTS.read_text())
    for database in ("sqlite", "pg"):
        for workload in ("early-ga", "evolved"):
            costs = costs_for(data, database, workload)
            assert costs.evaluation_s > 0 and costs.result_s > 0 and costs.boundary_s > 0
    assert {p["workers"] for p in data["measured_efficiency"]} >= {1, 2}
    for figure in data["figures"].values():
        assert figure["command"] and figure["date"] and figure["runs"]


def test_the_model_script_prints_the_validation_and_predictions_as_json() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["benchmark"] == "scaling_model"
    assert {row["workers"] for row in figures["validation"]} >= {1, 2}
    rows = figures["predictions"]
    assert {row["case"] for row in rows} >= {
        "one experiment, Postgres",
        "study of 50, Postgres",
        "study of 50, Postgres, several coordinators",
    }
    assert all(0 < row["efficiency"] <= 1 for row in rows)


def test_a_saturated_postgres_caps_commits_at_its_transaction_rate_however_many_coordinators() -> (
    None
):
    # Every result and boundary is one write transaction of 0.01 s of the server's time.
    costs = EXACT.scaled(
        evaluation_s=0.002, single_writer=False, db_transaction_s=0.01, result_s=0.001
    )
    for coordinators in (2, 4):
        scenario = Scenario(
            workers=16, experiments=4, batch_size=5, generations=6, coordinators=coordinators
        )
        outcome = simulate(costs, scenario)
        commits_per_s = outcome.generations_per_s * (outcome.jobs_per_generation + 1)
        assert commits_per_s <= 1 / costs.db_transaction_s * 1.001
        assert outcome.bottleneck == "database"
    # Without a capacity the same coordinators are not held back by the server.
    free = simulate(costs.scaled(db_transaction_s=0.0), scenario)
    assert free.generations_per_s > 2 * outcome.generations_per_s


def test_bytes_written_cost_the_database_server_time_in_proportion() -> None:
    base = EXACT.scaled(evaluation_s=0.002, single_writer=False, result_s=0.0001)
    heavy = base.scaled(db_byte_s=1e-6, result_bytes_per_chromosome=1000.0)
    scenario = Scenario(workers=8, experiments=4, batch_size=4, generations=6, coordinators=4)
    outcome = simulate(heavy, scenario)
    # A result of 4 chromosomes writes 4000 bytes: 4 ms of the server's time.
    assert outcome.generations_per_s * outcome.jobs_per_generation <= 1 / 0.004 * 1.001
    assert outcome.utilisation["database"] >= 0.85


def test_a_replayed_workload_is_the_evaluation_the_model_counts() -> None:
    times = {(0, g): np.full(EXACT.population, 0.01 * (g + 1)) for g in range(5)}
    outcome = simulate(
        EXACT.scaled(individual_cv=0.9), Scenario(workers=1, generations=5, workload=times)
    )
    # The window holds generations 1-4 (after the warm-up): their replayed times, not draws.
    evaluation = sum(0.01 * (g + 1) * EXACT.population for g in range(1, 5))
    assert outcome.efficiency * outcome.window_s == pytest.approx(evaluation, rel=1e-9)


def test_the_window_starts_after_the_warm_up_generations() -> None:
    longer = simulate(EXACT, Scenario(workers=2, generations=8, warm_up=1)).window_s
    shorter = simulate(EXACT, Scenario(workers=2, generations=8, warm_up=4)).window_s
    assert shorter < longer
    with pytest.raises(ValueError, match="warm_up"):
        simulate(EXACT, Scenario(workers=1, generations=3, warm_up=3))
