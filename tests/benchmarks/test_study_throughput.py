"""`benchmarks/study_throughput.py` computes its figures as it says and runs end to end on a
tiny workload (no timing is judged)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.study_throughput import (
    core_seconds,
    executed_robot_steps,
    ratios,
    worker_time,
    workload,
)

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "study_throughput.py"


def test_a_stopped_copy_executed_its_steps_and_a_survivor_all_of_them() -> None:
    assert executed_robot_steps(2000, [-1, 150, 1, -1, 2000]) == 2000 + 150 + 1 + 2000 + 2000


def test_the_core_seconds_add_up_to_cores_times_wall_with_other_processes_the_rest() -> None:
    account = core_seconds(
        wall_s=10.0,
        cores=2,
        evaluation_s=12.0,
        workers_s=13.0,
        coordinator_s=1.0,
        redis_s=0.5,
        machine_busy_s=18.0,
        machine_idle_s=2.0,
    )
    assert account["workers beyond evaluation"] == pytest.approx(1.0)
    assert account["other processes"] == pytest.approx(18.0 - 14.5)
    assert account["idle"] == pytest.approx(2.0)
    assert sum(account.values()) == pytest.approx(20.0)


def test_the_ratio_is_throughput_against_twice_the_single_core_figure() -> None:
    run = {
        "wall_s": 10.0,
        "robot_steps": 30e6,
        "core_s": {"evaluation": 16.0, "other processes": 4.0},
        "workers_s": worker_time(10.0, 2, run_s=15.0, runqueue_s=3.0),
    }
    figures = ratios(run, reference=2 * 2e6, bench_per_cpu_s=2.5e6)
    assert figures["robot_steps_per_s"] == pytest.approx(3e6)
    assert figures["ratio"] == pytest.approx(0.75)
    # The cores others left: 2 x 10 - 4 = 16 core-seconds, worth 40 M robot-steps.
    assert figures["ratio_of_available_cores"] == pytest.approx(30 / 40)
    assert figures["evaluation_speed_of_bench"] == pytest.approx(30e6 / 16.0 / 2.5e6)
    # Never waiting for a core, each worker's 10 s would have been 15 + 2 s / 2 = 8.5 s.
    assert figures["ratio_without_waiting_for_a_core"] == pytest.approx(30e6 / 8.5 / 5e6)


def test_the_workers_time_is_computing_waiting_for_a_core_or_waiting_for_work() -> None:
    split = worker_time(10.0, 2, run_s=15.0, runqueue_s=3.0)
    assert split == {"computing": 15.0, "waiting for a core": 3.0, "waiting for work": 2.0}
    assert sum(split.values()) == pytest.approx(2 * 10.0)


def test_the_workload_is_the_study_plans_first_runs_cut_to_the_given_generations() -> None:
    specs = workload("full", runs=5, generations=3)
    assert len(specs) == 5 and len({s.name for s in specs}) == 5
    assert {s.ga.generations for s in specs} == {3}
    assert {(s.ga.population_size, s.evaluation.copies, s.evaluation.steps) for s in specs} == {
        (100, 5, 2000)
    }


@pytest.mark.slow
def test_the_embedded_run_reports_every_figure_on_a_tiny_workload() -> None:
    done = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            *("--budget", "reduced", "--runs", "2", "--generations", "2"),
            *("--modes", "local", "--repeats", "1", "--bench-repeats", "1", "--json"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    (run,) = figures["modes"]["local"]
    assert run["generations"] == 2 * 2
    # 2 runs x 2 generations x 30 individuals x 3 copies, each copy 1..1000 steps.
    assert 2 * 2 * 30 * 3 <= run["robot_steps"] <= 2 * 2 * 30 * 3 * 1000
    assert sum(run["core_s"].values()) == pytest.approx(figures["workers"] * run["wall_s"])
    assert run["core_s"]["evaluation"] > 0 and run["ratio"] > 0
    assert sum(run["workers_s"].values()) == pytest.approx(figures["workers"] * run["wall_s"])
    assert len(figures["bench_evaluate_robot_steps_per_s"]) == 2
