"""What a spec will cost, said before ``umevo run`` or ``umevo submit`` starts it.

The figures come from :mod:`server.specs.estimate` (the API's ``/experiments/validate``
reports the same); this module words them for a terminal and refuses, without ``--yes``, a
run estimated above ``UMEVO_CONFIRM_CORE_HOURS``.
"""

from __future__ import annotations

from core.spec import ExperimentSpec
from server.settings import Settings
from server.specs import ComputeEstimate, describe_estimate, estimate_compute

YES_HELP = "start even above the estimated-compute threshold UMEVO_CONFIRM_CORE_HOURS (default 1)"


class NeedsConfirmation(Exception):  # noqa: N818 (reads as what the user must give)
    """A run above the confirmation threshold, asked for without ``--yes`` (exit code 2)."""

    exit_code = 2


def estimate_line(estimate: ComputeEstimate, local_processes: int | None = None) -> str:
    """'estimated compute: up to N robot-steps, about H CPU core-hours ...' (one line)."""
    from server.specs.estimate import about, spell_duration

    line = f"estimated compute: {describe_estimate(estimate)}"
    if local_processes:
        wall = spell_duration(estimate.wall_hours(local_processes))
        plural = "es" if local_processes > 1 else ""
        line += f"; {about(wall)} on {local_processes} local process{plural}"
    return line


def confirm_compute(
    spec: ExperimentSpec, source: str, settings: Settings, yes: bool, command: str
) -> ComputeEstimate:
    """The spec's estimate; :class:`NeedsConfirmation` above the threshold unless ``yes``."""
    estimate = estimate_compute(spec, settings.robot_steps_per_core_s)
    limit = settings.confirm_core_hours
    if yes or estimate.cpu_core_hours <= limit:
        return estimate
    ga, ev = spec.ga, spec.evaluation
    raise NeedsConfirmation(
        f"{source} would take {describe_estimate(estimate)}: more than "
        f"UMEVO_CONFIRM_CORE_HOURS={limit:g}, so it was not started.\n"
        f"  To start it anyway, add --yes: umevo {command} {source} --yes\n"
        f"  To make it cheaper, lower ga.population_size ({ga.population_size}), "
        f"ga.generations ({ga.generations}), evaluation.copies ({ev.copies}) or "
        f"evaluation.steps ({ev.steps})."
    )
