"""benchmarks/sim_speedup.py: the side-by-side comparison of two checkouts' simulators."""

import pytest

from benchmarks import sim_speedup
from server.cli.bench import bench_evaluate, bench_sim


def test_bench_reports_cpu_time_figures_beside_wall_time():
    for figures in (bench_sim(2, 1, 20, 1), bench_evaluate(2, 1, 20, 1)):
        assert figures["robot_steps_per_cpu_s"] == pytest.approx(
            figures["robot_steps"] / figures["cpu_s"]
        )
        assert figures["cpu_s"] > 0.0


def test_a_tree_compared_with_itself_gives_the_same_results():
    report = sim_speedup.compare(sim_speedup.HERE, rounds=1, repeats=1)
    for workload in ("sim", "evaluate"):
        row = report[workload]
        assert row["same_results"] is True
        assert row["baseline"]["robot_steps"] == row["tree"]["robot_steps"] > 100_000
        assert row["speedup"] == pytest.approx(
            row["tree"]["robot_steps_per_cpu_s"] / row["baseline"]["robot_steps_per_cpu_s"]
        )
    assert report["target_robot_steps_per_s"] == 3.0e6
