"""Sweeps: checking one, submitting its grid as one group, reading a group back."""

from __future__ import annotations

import hashlib
import json
from collections import Counter

from server.api.group_schemas import (
    ConfigurationOut,
    MemberOut,
    SweepCheckOut,
    SweepOut,
    SweepPageOut,
    SweepSummary,
)
from server.api.services import quotas
from server.api.services.experiments import check_server_limits, summary
from server.api.token import is_admin
from server.errors import (
    ConfirmationRequired,
    ConflictError,
    ErrorItem,
    InvalidRequest,
    NotFoundError,
    QuotaExceeded,
)
from server.settings import Settings
from server.specs import ComputeEstimate, SpecError, describe_estimate
from server.specs.sweep import Sweep, describe_configuration, grid_fields, load_sweep_text
from server.storage.base import Storage
from server.storage.errors import Conflict, NotFound
from server.storage.group_records import GroupRecord, MemberInput
from server.storage.records import ExperimentRecord

_PAGE = 1000  # the storage's largest page


def read_sweep(body: bytes, settings: Settings) -> Sweep:
    """The sweep in a YAML or JSON body, validated, every experiment within the server's
    limits; :class:`InvalidRequest` naming each problem."""
    try:
        sweep = load_sweep_text(body, "the body", settings.max_sweep_experiments)
    except SpecError as exc:
        raise InvalidRequest(exc.items[0].message, items=exc.items) from None
    for point in sweep.points:
        try:
            check_server_limits(point.spec, settings)
        except InvalidRequest as exc:
            where = describe_configuration(point.configuration)
            items = [
                item.model_copy(update={"message": f"with {where}: {item.message}"})
                for item in exc.detail()
            ]
            raise InvalidRequest(items[0].message, items=items) from None
    return sweep


def check(body: bytes, settings: Settings) -> SweepCheckOut:
    sweep = read_sweep(body, settings)
    rate = settings.robot_steps_per_core_s
    robot_steps = sweep.robot_steps()
    return SweepCheckOut(
        name=sweep.name,
        experiments=len(sweep.points),
        configurations=sweep.configurations,
        seeds=list(sweep.seeds),
        fields=list(sweep.grid),
        names=[point.spec.name for point in sweep.points],
        robot_steps=robot_steps,
        cpu_core_hours=ComputeEstimate(robot_steps, rate).cpu_core_hours,
        robot_steps_per_core_s=rate,
    )


def group_id_for(owner: str, idempotency_key: str) -> str:
    digest = hashlib.sha256(f"sweep\n{owner}\n{idempotency_key}".encode()).hexdigest()
    return f"swp-{digest[:24]}"


def check_confirmation(sweep: Sweep, settings: Settings, confirm: bool) -> None:
    """:class:`ConfirmationRequired` (428) for a grid estimated above
    ``UMEVO_CONFIRM_CORE_HOURS`` in all, unless confirmed."""
    estimate = ComputeEstimate(sweep.robot_steps(), settings.robot_steps_per_core_s)
    limit = settings.confirm_core_hours
    if confirm or estimate.cpu_core_hours <= limit:
        return
    raise ConfirmationRequired(
        f"the sweep's {len(sweep.points)} experiments would take {describe_estimate(estimate)}: "
        f"more than UMEVO_CONFIRM_CORE_HOURS={limit:g}, so it needs confirming; nothing was "
        "stored",
        field=quotas.CONFIRM_HEADER,
        value=round(estimate.cpu_core_hours, 3),
        fix=f"to start it anyway, send the header '{quotas.CONFIRM_HEADER}: yes' (umevo sweep "
        "--yes; Client.submit_sweep(sweep, confirm=True)); to make it cheaper, sweep fewer "
        "values or seeds or lower the base spec's budget",
    )


def check_quotas(storage: Storage, settings: Settings, sweep: Sweep, owner: str) -> None:
    """:class:`QuotaExceeded` (429) when the sweep's experiments would take ``owner`` above a
    quota of work in flight (the administrator has none)."""
    if is_admin(owner) or not (settings.quota_experiments or settings.quota_core_hours):
        return
    use = quotas.in_flight(storage, settings, owner)
    adds = ComputeEstimate(sweep.robot_steps(), settings.robot_steps_per_core_s).cpu_core_hours
    items = []
    limit = settings.quota_experiments
    if limit and use.experiments + len(sweep.points) > limit:
        items.append(
            ErrorItem(
                field="UMEVO_QUOTA_EXPERIMENTS",
                message=f"{owner!r} has {use.experiments} unfinished experiments and the sweep "
                f"adds {len(sweep.points)}: {use.experiments + len(sweep.points)} is above the "
                f"quota UMEVO_QUOTA_EXPERIMENTS={limit}; nothing was stored",
                value=use.experiments,
                fix="sweep fewer values or seeds, or wait for your experiments to finish; the "
                "server's operator may raise UMEVO_QUOTA_EXPERIMENTS",
            )
        )
    hours = settings.quota_core_hours
    if hours and use.core_hours + adds > hours:
        items.append(
            ErrorItem(
                field="UMEVO_QUOTA_CORE_HOURS",
                message=f"{owner!r} has {use.core_hours:.2f} estimated CPU core-hours in flight "
                f"and the sweep adds {adds:.2f}: {use.core_hours + adds:.2f} is above the quota "
                f"UMEVO_QUOTA_CORE_HOURS={hours:g}; nothing was stored",
                value=round(use.core_hours, 3),
                fix="sweep fewer values or seeds or a smaller budget, or wait for your "
                "experiments to finish; the server's operator may raise UMEVO_QUOTA_CORE_HOURS",
            )
        )
    if items:
        raise QuotaExceeded(items[0].message, items=items)


def submit(
    storage: Storage,
    settings: Settings,
    body: bytes,
    owner: str,
    idempotency_key: str | None,
    confirm: bool = False,
) -> SweepOut:
    """Store the sweep's experiments as one group, all or none.

    Refused first: an invalid sweep or a server limit (422), an unconfirmed grid above
    UMEVO_CONFIRM_CORE_HOURS (428), then the owner's quotas (429; not for a retry of a stored
    sweep)."""
    sweep = read_sweep(body, settings)
    check_confirmation(sweep, settings, confirm)
    group_id = None if idempotency_key is None else group_id_for(owner, idempotency_key)
    try:
        with quotas.SUBMITTING:
            if group_id is None or not _exists(storage, group_id):
                check_quotas(storage, settings, sweep, owner)
            group = store(storage, sweep, owner, group_id)
    except Conflict as exc:
        raise ConflictError(
            f"Idempotency-Key {idempotency_key!r} was already used for a different sweep "
            f"(group {group_id})",
            field="Idempotency-Key",
            value=idempotency_key,
            fix="use a new Idempotency-Key for a new sweep",
        ) from exc
    return detail(storage, group)


def _exists(storage: Storage, group_id: str) -> bool:
    try:
        storage.get_group(group_id)
    except NotFound:
        return False
    return True


def store(storage: Storage, sweep: Sweep, owner: str | None, group_id: str | None) -> GroupRecord:
    """Create the sweep's group and experiments in one transaction (the CLI's local run too)."""
    members = [
        MemberInput(
            spec=point.spec.model_dump(mode="json"),
            seed=point.seed,
            name=point.spec.name,
            configuration=point.configuration,
        )
        for point in sweep.points
    ]
    return storage.create_group(
        sweep.name, sweep.definition, members, owner=owner, group_id=group_id
    )


def _experiments(storage: Storage, group_id: str) -> dict[str, ExperimentRecord]:
    found: dict[str, ExperimentRecord] = {}
    while True:
        page = storage.list_experiments(group_id=group_id, limit=_PAGE, offset=len(found))
        found.update((r.id, r) for r in page.items)
        if not page.items or len(found) >= page.total:
            return found


def _seeds(group: GroupRecord) -> list[int]:
    return list(dict.fromkeys(member.seed for member in group.members))


def _summary(group: GroupRecord, records: dict[str, ExperimentRecord]) -> SweepSummary:
    configurations = {json.dumps(m.configuration, sort_keys=True) for m in group.members}
    statuses = Counter(r.status.value for r in records.values())
    return SweepSummary(
        id=group.id,
        name=group.name,
        owner=group.owner,
        created_at=group.created_at,
        fields=grid_fields(group.definition),
        seeds=_seeds(group),
        experiment_count=len(group.members),
        configuration_count=len(configurations),
        statuses=dict(sorted(statuses.items())),
    )


def detail(storage: Storage, group: GroupRecord) -> SweepOut:
    records = _experiments(storage, group.id)
    labels = storage.labels(list(records))
    index: dict[str, int] = {}
    configurations: list[ConfigurationOut] = []
    members = []
    for member in group.members:
        key = json.dumps(member.configuration, sort_keys=True)
        if key not in index:
            index[key] = len(configurations)
            configurations.append(
                ConfigurationOut(
                    index=len(configurations),
                    configuration=member.configuration,
                    label=describe_configuration(member.configuration),
                    experiment_ids=[],
                )
            )
        configurations[index[key]].experiment_ids.append(member.experiment_id)
        record = records.get(member.experiment_id)
        members.append(
            MemberOut(
                position=member.position,
                configuration_index=index[key],
                configuration=member.configuration,
                seed=member.seed,
                experiment=None if record is None else summary(record, labels[record.id]),
            )
        )
    return SweepOut(
        **_summary(group, records).model_dump(),
        definition=group.definition,
        configurations=configurations,
        members=members,
    )


def get(storage: Storage, group_id: str) -> SweepOut:
    try:
        group = storage.get_group(group_id)
    except NotFound:
        raise NotFoundError(
            f"no sweep {group_id!r}",
            field="sweep",
            value=group_id,
            fix="check the id; GET /sweeps lists the sweeps",
        ) from None
    return detail(storage, group)


def page(storage: Storage, limit: int, offset: int) -> SweepPageOut:
    groups = storage.list_groups(limit=limit, offset=offset)
    return SweepPageOut(
        items=[_summary(g, _experiments(storage, g.id)) for g in groups.items],
        total=groups.total,
        limit=groups.limit,
        offset=groups.offset,
    )
