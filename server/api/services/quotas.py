"""What a submission must pass besides the spec's own limits: a confirmation above
``UMEVO_CONFIRM_CORE_HOURS`` (as ``umevo submit`` asks for ``--yes``), and the per-token
quotas of work in flight (``UMEVO_QUOTA_EXPERIMENTS``, ``UMEVO_QUOTA_CORE_HOURS``).

A token's work in flight is its unfinished experiments (queued, running, paused) and the
estimated CPU core-hours of the generations they have left. The administrator's token (the
server's own) is not limited: it is the operator's. The check and the store run under one
lock per process (``SUBMITTING``), so concurrent submissions to one server cannot overshoot
a quota together; two API processes on one database each check on their own (simultaneous
submissions may then pass a quota by the number of processes less one).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass

from pydantic import ValidationError

from core.spec import ExperimentSpec
from server.api.token import is_admin
from server.errors import ConfirmationRequired, ErrorItem, QuotaExceeded
from server.settings import Settings
from server.specs.estimate import about, describe_estimate, estimate_compute, spell_core_hours
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, ExperimentStatus

CONFIRM_HEADER = "Confirm-Compute"
UNFINISHED = (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING, ExperimentStatus.PAUSED)
_PAGE = 200
#: One process's submissions, one at a time from the quota check to the stored row.
SUBMITTING = threading.Lock()


def confirmed(value: str | None) -> bool:
    """Whether a ``Confirm-Compute`` header value confirms (``yes``, any case)."""
    return value is not None and value.strip().lower() == "yes"


SUBMIT_YES = "umevo submit --yes; Client.submit(spec, confirm=True)"


def check_confirmation(
    spec: ExperimentSpec, settings: Settings, confirm: bool, *, how: str = SUBMIT_YES
) -> None:
    """:class:`ConfirmationRequired` (428) for a spec estimated above
    ``UMEVO_CONFIRM_CORE_HOURS`` that was not confirmed (``how``: the client's ways to)."""
    estimate = estimate_compute(spec, settings.robot_steps_per_core_s)
    limit = settings.confirm_core_hours
    if confirm or estimate.cpu_core_hours <= limit:
        return
    ga, ev = spec.ga, spec.evaluation
    hours = estimate.cpu_core_hours
    raise ConfirmationRequired(
        f"the spec would take {describe_estimate(estimate)}: more than "
        f"UMEVO_CONFIRM_CORE_HOURS={limit:g}, so it needs confirming; nothing was stored",
        field=CONFIRM_HEADER,
        value=round(hours, 3),
        fix=f"to start it anyway, send the header '{CONFIRM_HEADER}: yes' ({how}); to make "
        "it cheaper, lower "
        f"ga.population_size ({ga.population_size}), ga.generations ({ga.generations}), "
        f"evaluation.copies ({ev.copies}) or evaluation.steps ({ev.steps}); the server's "
        f"operator may raise UMEVO_CONFIRM_CORE_HOURS (now {limit:g}, this spec "
        f"{about(spell_core_hours(hours))})",
    )


@dataclass(frozen=True)
class InFlight:
    """A token's unfinished experiments and the core-hours their remaining generations take."""

    experiments: int
    core_hours: float


def core_hours_left(record: ExperimentRecord, settings: Settings) -> float:
    """The estimated CPU core-hours of the generations ``record`` has left (0 for a stored
    spec this server can no longer read: it cannot run here either)."""
    try:
        spec = ExperimentSpec.model_validate(record.spec)
    except ValidationError:
        return 0.0
    generations = spec.ga.generations
    left = max(0, generations - record.current_generation) / generations
    return estimate_compute(spec, settings.robot_steps_per_core_s).cpu_core_hours * left


def in_flight(storage: Storage, settings: Settings, owner: str) -> InFlight:
    experiments, hours = 0, 0.0
    for record in _unfinished(storage, owner):
        experiments += 1
        hours += core_hours_left(record, settings)
    return InFlight(experiments, hours)


def _unfinished(storage: Storage, owner: str) -> Iterator[ExperimentRecord]:
    for status in UNFINISHED:
        offset = 0
        while True:
            page = storage.list_experiments(status=status, owner=owner, limit=_PAGE, offset=offset)
            yield from page.items
            offset += len(page.items)
            if not page.items or offset >= page.total:
                break


def check_quotas(
    storage: Storage, settings: Settings, spec: ExperimentSpec, owner: str, *, experiments: int = 1
) -> None:
    """:class:`QuotaExceeded` (429) naming the quota, the token's use and the setting, when
    ``spec``'s compute and ``experiments`` more unfinished experiments (0: an extension of
    one already counted) would take ``owner`` above a quota; nothing for the administrator."""
    if is_admin(owner) or not (settings.quota_experiments or settings.quota_core_hours):
        return
    use = in_flight(storage, settings, owner)
    items: list[ErrorItem] = []
    limit = settings.quota_experiments
    if limit and experiments and use.experiments + experiments > limit:
        items.append(
            ErrorItem(
                field="UMEVO_QUOTA_EXPERIMENTS",
                message=f"{owner!r} has {use.experiments} unfinished experiments (queued, "
                f"running or paused), the quota UMEVO_QUOTA_EXPERIMENTS={limit}; nothing "
                "was stored",
                value=use.experiments,
                fix="wait for one to finish or cancel one (POST /experiments/{id}/cancel), "
                "then submit again; the server's operator may raise UMEVO_QUOTA_EXPERIMENTS",
            )
        )
    hours_limit = settings.quota_core_hours
    adds = estimate_compute(spec, settings.robot_steps_per_core_s).cpu_core_hours
    if hours_limit and use.core_hours + adds > hours_limit:
        items.append(
            ErrorItem(
                field="UMEVO_QUOTA_CORE_HOURS",
                message=f"{owner!r} has {use.core_hours:.2f} estimated CPU core-hours in flight "
                f"(the generations its {use.experiments} unfinished experiments have left) and "
                f"this spec adds {adds:.2f}: {use.core_hours + adds:.2f} is above the quota "
                f"UMEVO_QUOTA_CORE_HOURS={hours_limit:g}; nothing was stored",
                value=round(use.core_hours, 3),
                fix="wait for your experiments to finish, cancel one, or submit a smaller "
                "spec; the server's operator may raise UMEVO_QUOTA_CORE_HOURS",
            )
        )
    if items:
        raise QuotaExceeded(items[0].message, items=items)
