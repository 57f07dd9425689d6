"""`umevo bench sim`'s CPU figure is the repeat with the lowest CPU time per robot-step,
counted with that repeat's own steps (kernel 2's environment sensing with kernel 2:
tests/core/sim/test_env_run.py)."""

from __future__ import annotations

import pytest

from server.cli.bench import bench_sim


@pytest.mark.parametrize("kernel", [1, 2])
def test_bench_sim_reports_the_lowest_cpu_time_per_robot_step_with_its_own_count(
    kernel: int,
) -> None:
    figures = bench_sim(individuals=2, copies=2, steps=60, repeats=2, kernel=kernel)
    assert figures["kernel"] == kernel
    assert 0 < figures["cpu_robot_steps"] <= 2 * 2 * 60
    assert figures["robot_steps_per_cpu_s"] == figures["cpu_robot_steps"] / figures["cpu_s"]
    assert figures["robot_steps_per_s"] == figures["robot_steps"] / figures["wall_s"]
    assert "lowest process CPU time per robot-step" in figures["cpu_figure"]
