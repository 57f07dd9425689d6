"""Submitting, listing and steering experiments."""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from typing import Any, Literal

from pydantic import ValidationError

from core.spec import ExperimentSpec
from server import extension
from server.api.schemas import (
    BestSoFarOut,
    ExperimentDetail,
    ExperimentPageOut,
    ExperimentSummary,
    RollbackOut,
    Timings,
    WorkerRejectionsOut,
)
from server.api.services import quotas
from server.api.token import is_admin
from server.errors import ConflictError, ErrorItem, Forbidden, InvalidRequest
from server.events import experiment_event
from server.settings import Settings
from server.storage.base import Storage
from server.storage.errors import Conflict, NotFound
from server.storage.group_records import ExperimentLabels
from server.storage.records import ExperimentRecord, ExperimentStatus

MAX_PAGE = 200
Action = Literal["cancel", "pause", "resume"]


# -- submission --------------------------------------------------------------------------------


def check_server_limits(spec: ExperimentSpec, settings: Settings) -> None:
    """Raise :class:`InvalidRequest` listing every server limit the spec exceeds."""
    ga, ev = spec.ga, spec.evaluation
    checks = [
        ("ga.population_size", ga.population_size, settings.max_population, "MAX_POPULATION"),
        ("ga.generations", ga.generations, settings.max_generations, "MAX_GENERATIONS"),
        ("evaluation.copies", ev.copies, settings.max_copies, "MAX_COPIES"),
        ("evaluation.steps", ev.steps, settings.max_steps, "MAX_STEPS"),
    ]
    items = [
        ErrorItem(
            field=field,
            message=f"{field}={value} exceeds the limit {limit}; lower it or raise "
            f"UMEVO_{env} on the server",
            value=value,
            fix=f"lower {field} to at most {limit}, or raise UMEVO_{env}",
        )
        for field, value, limit, env in checks
        if value > limit
    ]
    robot_steps = spec.robot_steps()
    if robot_steps > settings.max_robot_steps:
        items.append(
            ErrorItem(
                field="robot_steps",
                message=(
                    "ga.population_size*ga.generations*evaluation.copies*evaluation.steps="
                    f"{robot_steps} robot-steps exceeds the limit {settings.max_robot_steps}; "
                    "lower one of them or raise UMEVO_MAX_ROBOT_STEPS"
                ),
                value=robot_steps,
                fix="lower the population, generations, copies or steps, or raise "
                "UMEVO_MAX_ROBOT_STEPS",
            )
        )
    if items:
        raise InvalidRequest(items[0].message, items=items)


def experiment_id_for(owner: str, idempotency_key: str) -> str:
    """The deterministic id of an owner's idempotency key (the same key, the same id)."""
    digest = hashlib.sha256(f"{owner}\n{idempotency_key}".encode()).hexdigest()
    return f"exp-{digest[:24]}"


def submit(
    storage: Storage,
    settings: Settings,
    spec: ExperimentSpec,
    owner: str,
    idempotency_key: str | None,
    confirm: bool = False,
) -> ExperimentDetail:
    """Store a validated spec as a queued experiment (or return the one its key created).

    Refused first: a server limit (422), an unconfirmed spec above UMEVO_CONFIRM_CORE_HOURS
    (428), then the owner's quotas (429; not for a retry of a stored submission).
    """
    check_server_limits(spec, settings)
    quotas.check_confirmation(spec, settings, confirm)
    experiment_id = None if idempotency_key is None else experiment_id_for(owner, idempotency_key)
    replayed = experiment_id is not None and _exists(storage, experiment_id)
    try:
        with quotas.SUBMITTING:
            if experiment_id is None or not _exists(storage, experiment_id):
                quotas.check_quotas(storage, settings, spec, owner)
            record = storage.create_experiment(
                spec.model_dump(mode="json"),
                seed=spec.seed,
                name=spec.name,
                owner=owner,
                experiment_id=experiment_id,
            )
    except Conflict as exc:
        raise ConflictError(
            f"Idempotency-Key {idempotency_key!r} was already used for a different spec "
            f"(experiment {experiment_id})",
            field="Idempotency-Key",
            value=idempotency_key,
            fix="use a new Idempotency-Key for a new experiment",
        ) from exc
    if not replayed:
        experiment_event("submitted", record.id, 0, name=record.name, owner=owner)
    return detail(storage, record)


def _exists(storage: Storage, experiment_id: str) -> bool:
    try:
        storage.get_experiment(experiment_id)
    except NotFound:
        return False
    return True


# -- reading -----------------------------------------------------------------------------------


def load_spec(record: ExperimentRecord) -> ExperimentSpec:
    """The stored spec as the model (it was stored validated; a failure means a version skew)."""
    try:
        return ExperimentSpec.model_validate(record.spec)
    except ValidationError as exc:
        raise ConflictError(
            f"the stored spec of experiment {record.id!r} no longer validates on this server "
            f"version ({exc.error_count()} error(s))",
            field="spec",
            fix="run it with the umevo version that created it",
        ) from exc


def _generations(record: ExperimentRecord) -> int:
    ga: Any = record.spec.get("ga") or {}
    value = ga.get("generations") if isinstance(ga, dict) else None
    return int(value) if isinstance(value, int) and value > 0 else 1


def summary(record: ExperimentRecord, labels: ExperimentLabels | None = None) -> ExperimentSummary:
    generations = _generations(record)
    if record.status == ExperimentStatus.COMPLETED:
        progress = 1.0
    else:
        progress = min(1.0, record.current_generation / generations)
    return ExperimentSummary(
        id=record.id,
        name=record.name,
        status=record.status,
        created_at=record.created_at,
        current_generation=record.current_generation,
        generations=generations,
        progress=progress,
        best_fitness=record.best_fitness,
        tags=list(labels.tags) if labels else [],
        archived=bool(labels and labels.archived),
        group_id=labels.group_id if labels else None,
    )


def running_s(storage: Storage, record: ExperimentRecord) -> float | None:
    """The time the experiment has spent running (None before it started): its complete
    generations' wall time, and the time its open generation has run since it started or
    since the experiment last changed (resumed, say), while it runs. The time it was paused
    (or queued) is not in it."""
    if record.started_at is None:
        return None
    time = storage.generation_time(record.id)
    running = time.complete_s
    if record.status == ExperimentStatus.RUNNING and time.open_started_at is not None:
        since = max(time.open_started_at, record.updated_at)
        running += max(0.0, (datetime.now(UTC) - since).total_seconds())
    return running


def detail(storage: Storage, record: ExperimentRecord) -> ExperimentDetail:
    best = None
    if (
        record.best_fitness is not None
        and record.best_generation is not None
        and record.best_individual is not None
    ):
        best = BestSoFarOut(
            fitness=record.best_fitness,
            generation=record.best_generation,
            index=record.best_individual,
        )
    elapsed = running_s(storage, record)
    labels = storage.labels([record.id])[record.id]
    return ExperimentDetail(
        **summary(record, labels).model_dump(),
        seed=record.seed,
        owner=record.owner,
        spec=record.spec,
        best=best,
        timings=Timings(
            created_at=record.created_at,
            updated_at=record.updated_at,
            started_at=record.started_at,
            finished_at=record.finished_at,
            elapsed_s=elapsed,
        ),
        **rejections(storage, record.id),
        error=record.error,
        rollbacks=[
            RollbackOut(
                epoch=r.epoch,
                from_generation=r.from_generation,
                reached_generation=r.reached_generation,
                identity=r.identity,
                reason=r.reason,
                at=r.created_at,
                reopened=r.reopened,
            )
            for r in storage.rollbacks(record.id)
        ],
        note=labels.note,
        archived_at=labels.archived_at,
    )


#: How many workers ``GET /experiments/{id}`` names in its refusals (their names are claims:
#: a forger may use any number of them).
REJECTIONS_BY_WORKER = 20


def rejections(storage: Storage, experiment_id: str) -> dict[str, Any]:
    """The experiment's refused results: how many, by reason, and by worker (the most)."""
    by_reason = storage.count_rejected_by_kind(experiment_id)
    workers, tallies = storage.rejection_tallies(experiment_id, limit=REJECTIONS_BY_WORKER)
    return {
        "rejected_results": sum(by_reason.values()),
        "rejected_by_reason": by_reason,
        "rejected_unstored": storage.count_rejected_unstored(experiment_id),
        "rejected_workers": workers,
        "rejected_by_worker": [
            WorkerRejectionsOut(worker=t.worker, total=t.total, by_reason=dict(t.by_kind))
            for t in tallies
        ],
    }


def get(storage: Storage, experiment_id: str) -> ExperimentDetail:
    return detail(storage, storage.get_experiment(experiment_id))


def page(
    storage: Storage,
    status: ExperimentStatus | None,
    limit: int,
    offset: int,
    *,
    archived: bool | None = False,
    tag: str | None = None,
    group_id: str | None = None,
) -> ExperimentPageOut:
    """A page of summaries; archived experiments only with ``archived`` True or None (both)."""
    result = storage.list_experiments(
        status=status, limit=limit, offset=offset, archived=archived, tag=tag, group_id=group_id
    )
    labels = storage.labels([r.id for r in result.items])
    return ExperimentPageOut(
        items=[summary(r, labels[r.id]) for r in result.items],
        total=result.total,
        limit=result.limit,
        offset=result.offset,
    )


# -- steering ----------------------------------------------------------------------------------

_EVENT = {"cancel": "cancelled", "pause": "paused", "resume": "resumed"}
_TARGET = {
    "cancel": ExperimentStatus.CANCELLED,
    "pause": ExperimentStatus.PAUSED,
    "resume": ExperimentStatus.RUNNING,
}


def check_owner(record: ExperimentRecord, actor: str, action: str) -> None:
    """Raise :class:`Forbidden` (403) unless ``actor`` owns the experiment or is the admin."""
    if is_admin(actor) or record.owner == actor:
        return
    owner = repr(record.owner) if record.owner else "no user"
    raise Forbidden(
        f"experiment {record.id!r} belongs to {owner}; {actor!r} may not {action} it",
        field="Authorization",
        value=actor,
        fix=f"{action} it with its owner's token or the server's administrator token",
    )


EXTEND_YES = "umevo extend --yes; Client.extend(id, generations, confirm=True)"


def extend(
    storage: Storage,
    settings: Settings,
    experiment_id: str,
    generations: int,
    actor: str,
    confirm: bool = False,
) -> ExperimentDetail:
    """More generations for a completed, cancelled or paused experiment (`server.extension`).

    Admitted as a submission is: the new spec within the server's limits (422), the
    generations it has left to run confirmed above UMEVO_CONFIRM_CORE_HOURS (428), then the
    actor's quotas (429): a completed or cancelled experiment becomes unfinished again, a
    paused one is counted already and adds only its new generations' core-hours.
    """
    current = storage.get_experiment(experiment_id)
    check_owner(current, actor, "extend")
    extension.check_extendable(current, generations)
    spec = ExperimentSpec.model_validate(extension.extended_spec(current, generations))
    check_server_limits(spec, settings)
    paused = current.status == ExperimentStatus.PAUSED
    # What the extension asks the server to compute: the generations it adds to the ones a
    # paused experiment has in flight already, or all it has left to run otherwise.
    done = extension.stored_generations(current) if paused else current.current_generation
    work = spec.model_copy(
        update={"ga": spec.ga.model_copy(update={"generations": generations - done})}
    )
    quotas.check_confirmation(work, settings, confirm, how=EXTEND_YES)
    status = ExperimentStatus.PAUSED if paused else ExperimentStatus.RUNNING
    with quotas.SUBMITTING:
        quotas.check_quotas(storage, settings, work, actor, experiments=0 if paused else 1)
        extended = extension.extend(storage, current, generations, status)
    return detail(storage, extended)


def steer(storage: Storage, experiment_id: str, action: Action, actor: str) -> ExperimentDetail:
    """Cancel, pause or resume; an invalid move raises ``InvalidTransition`` (409).

    Only the experiment's owner or the administrator may steer it (403 otherwise, nothing
    changed). Resuming a queued experiment leaves it queued: the coordinator starts it in turn.
    """
    current = storage.get_experiment(experiment_id)
    check_owner(current, actor, action)
    if action == "resume" and current.status == ExperimentStatus.QUEUED:
        return detail(storage, current)
    record = storage.set_status(experiment_id, _TARGET[action])
    if record.status != current.status:
        experiment_event(_EVENT[action], record.id, record.current_generation, by=actor)
    return detail(storage, record)
