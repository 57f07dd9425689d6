"""The compute estimate: robot-steps as an upper bound, core-hours at the given throughput."""

from __future__ import annotations

import pytest

from core.spec import ExperimentSpec
from server.specs import describe_estimate, estimate_compute

WEEK_SPEC = {
    "ga": {"population_size": 2000, "generations": 20000},
    "evaluation": {"copies": 5, "steps": 5000},
}


def test_core_hours_are_robot_steps_over_the_throughput() -> None:
    estimate = estimate_compute(ExperimentSpec.model_validate(WEEK_SPEC), 1.8e6)
    assert estimate.robot_steps == 10**12
    assert estimate.cpu_core_hours == pytest.approx(10**12 / 1.8e6 / 3600)


def test_the_description_names_steps_hours_and_throughput() -> None:
    text = describe_estimate(estimate_compute(ExperimentSpec.model_validate(WEEK_SPEC), 1.8e6))
    assert "up to 1,000,000,000,000 robot-steps" in text
    assert "about 154 CPU core-hours (6.4 days on one core at 1.8M robot-steps/s)" in text
