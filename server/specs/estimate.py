"""What a spec will cost to run: robot-steps and CPU core-hours, before it starts.

Robot-steps are population x generations x copies x steps, an upper bound: a robot that dies
(a flat battery, a collision) stops costing anything. Core-hours divide that by one core's
measured throughput, ``UMEVO_ROBOT_STEPS_PER_CORE_S`` (``umevo bench evaluate``). The CLI
asks for ``--yes`` above ``UMEVO_CONFIRM_CORE_HOURS``; ``POST /experiments/validate`` reports
the same figures.
"""

from __future__ import annotations

from dataclasses import dataclass

from core.spec import ExperimentSpec


@dataclass(frozen=True)
class ComputeEstimate:
    """The most compute a spec can take, and the throughput the hours assume."""

    robot_steps: int
    robot_steps_per_core_s: float

    @property
    def cpu_core_hours(self) -> float:
        return self.robot_steps / self.robot_steps_per_core_s / 3600.0

    def wall_hours(self, cores: int) -> float:
        """The hours on ``cores`` cores evaluating in parallel (the GA's own time left out)."""
        return self.cpu_core_hours / max(1, cores)


def estimate_compute(spec: ExperimentSpec, robot_steps_per_core_s: float) -> ComputeEstimate:
    """The upper bound of ``spec``'s compute at ``robot_steps_per_core_s`` on one core."""
    return ComputeEstimate(spec.robot_steps(), robot_steps_per_core_s)


def spell_duration(hours: float) -> str:
    """Hours as a person says them: '40 s', '9 min', '2.5 h', '6.4 days'."""
    seconds = hours * 3600.0
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if hours < 48:
        return f"{hours:.1f} h"
    return f"{hours / 24:.1f} days"


def describe_estimate(estimate: ComputeEstimate) -> str:
    """One line: 'up to N robot-steps, about H CPU core-hours (D on one core) at R/core-s'."""
    return (
        f"up to {estimate.robot_steps:,} robot-steps (population x generations x copies x "
        f"steps; fewer if robots die early), about {estimate.cpu_core_hours:.3g} CPU "
        f"core-hours ({spell_duration(estimate.cpu_core_hours)} on one core) at "
        f"{estimate.robot_steps_per_core_s:.3g} robot-steps per core-second"
    )
