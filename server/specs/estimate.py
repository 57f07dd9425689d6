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
    """Hours as a person says them: 'under 1 s', '40 s', '9 min', '2.5 h', '6.4 days'."""
    seconds = hours * 3600.0
    if seconds < 1:
        return "under 1 s"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if hours < 48:
        return f"{hours:.1f} h"
    return f"{hours / 24:.1f} days"


def spell_core_hours(hours: float) -> str:
    """'under 0.01', '0.15', '2.5', '154' (CPU core-hours)."""
    if hours < 0.01:
        return "under 0.01"
    if hours < 1:
        return f"{hours:.2f}"
    if hours < 100:
        return f"{hours:.1f}"
    return f"{hours:,.0f}"


def about(amount: str) -> str:
    """'about 9 min', but 'under 1 s' as it is."""
    return amount if amount.startswith("under") else f"about {amount}"


def describe_estimate(estimate: ComputeEstimate) -> str:
    """'up to N robot-steps (an upper bound ...), about H CPU core-hours (D on one core ...)'."""
    rate = estimate.robot_steps_per_core_s
    shown_rate = f"{rate / 1e6:.3g}M" if rate >= 1e5 else f"{rate:,.0f}"
    return (
        f"up to {estimate.robot_steps:,} robot-steps (population x generations x copies x "
        "steps; robots that die early take fewer), "
        f"{about(spell_core_hours(estimate.cpu_core_hours))} CPU core-hours "
        f"({spell_duration(estimate.cpu_core_hours)} on one core at {shown_rate} "
        "robot-steps/s)"
    )
