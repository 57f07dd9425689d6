"""Groups: a sweep's experiments created together, in one transaction, and read back."""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.storage import codec
from server.storage.errors import Conflict, InvalidArgument, NotFound
from server.storage.group_records import (
    MAX_GROUP_SIZE,
    GroupMember,
    GroupPage,
    GroupRecord,
    MemberInput,
)
from server.storage.models import (
    ID_LENGTH,
    NAME_LENGTH,
    ExperimentRow,
    GroupMemberRow,
    GroupRow,
)
from server.storage.records import ExperimentStatus, JSONValue
from server.storage.retry import retrying
from server.storage.sql._base import SqlBase, check_page


def new_group_id() -> str:
    return "swp-" + secrets.token_hex(6)


def member_ids(group_id: str, count: int) -> list[str]:
    """The experiment ids of an idempotent group's members: derived from the group's id, so
    a retried submission names the same experiments."""
    digest = hashlib.sha256(group_id.encode()).hexdigest()[:16]
    return [f"exp-{digest}-{position:04d}" for position in range(count)]


class GroupsMixin(SqlBase):
    """Groups of experiments (sweeps)."""

    def create_group(
        self,
        name: str,
        definition: Mapping[str, JSONValue],
        members: Sequence[MemberInput],
        owner: str | None = None,
        *,
        group_id: str | None = None,
    ) -> GroupRecord:
        if not members:
            raise InvalidArgument("a group needs at least one experiment")
        if len(members) > MAX_GROUP_SIZE:
            raise InvalidArgument(
                f"a group of {len(members)} experiments is above the limit {MAX_GROUP_SIZE}"
            )
        given = group_id is not None
        chosen = codec.check_text(group_id or new_group_id(), "id", ID_LENGTH)
        group: dict[str, str | None] = {
            "id": chosen,
            "name": codec.check_text(name, "name", NAME_LENGTH),
            "owner": None if owner is None else codec.check_text(owner, "owner", NAME_LENGTH),
            "definition": codec.to_json(dict(definition), "definition"),
        }
        ids = (
            member_ids(chosen, len(members))
            if given
            else [codec.new_experiment_id() for _ in members]
        )
        rows = [
            (
                {
                    "id": experiment_id,
                    "name": codec.check_text(member.name, "name", NAME_LENGTH),
                    "spec": codec.to_json(dict(member.spec), "spec"),
                    "seed": codec.check_seed(member.seed),
                    "owner": group["owner"],
                },
                codec.to_json(dict(member.configuration), "configuration"),
            )
            for experiment_id, member in zip(ids, members, strict=True)
        ]
        return self._create_group(group, rows)

    @retrying
    def _create_group(
        self, group: dict[str, Any], rows: list[tuple[dict[str, Any], str]]
    ) -> GroupRecord:
        with self._write() as session:
            now = self._now()
            if not self._insert_ignore(session, GroupRow, {**group, "created_at": now}):
                stored = session.get_one(GroupRow, group["id"])
                if any(getattr(stored, key) != value for key, value in group.items()):
                    raise Conflict(
                        f"group {group['id']!r} already exists with a different sweep, name "
                        "or owner; choose another id"
                    )
                return _group_record(session, stored)
            ids = [experiment["id"] for experiment, _ in rows]
            taken = session.scalars(select(ExperimentRow.id).where(ExperimentRow.id.in_(ids)))
            clash = next(iter(taken), None)
            if clash is not None:
                raise Conflict(
                    f"experiment {clash!r} of group {group['id']!r} already exists; "
                    "nothing of the group was stored: choose another group id"
                )
            for position, (experiment, configuration) in enumerate(rows):
                session.add(
                    ExperimentRow(
                        **experiment,
                        status=ExperimentStatus.QUEUED.value,
                        created_at=now,
                        updated_at=now,
                        current_generation=0,
                    )
                )
                session.add(
                    GroupMemberRow(
                        group_id=group["id"],
                        position=position,
                        experiment_id=experiment["id"],
                        configuration=configuration,
                        seed=experiment["seed"],
                    )
                )
            session.flush()
            return _group_record(session, session.get_one(GroupRow, group["id"]))

    @retrying
    def get_group(self, group_id: str) -> GroupRecord:
        with self._read() as session:
            row = session.get(GroupRow, group_id)
            if row is None:
                raise NotFound("group", group_id)
            return _group_record(session, row)

    @retrying
    def list_groups(self, *, limit: int = 50, offset: int = 0) -> GroupPage:
        check_page(limit, offset)
        with self._read() as session:
            total = session.scalar(select(func.count()).select_from(GroupRow)) or 0
            rows = session.scalars(
                select(GroupRow)
                .order_by(GroupRow.created_at.desc(), GroupRow.id.desc())
                .limit(limit)
                .offset(offset)
            ).all()
            items = tuple(_group_record(session, row) for row in rows)
        return GroupPage(items=items, total=total, limit=limit, offset=offset)


def _group_record(session: Session, row: GroupRow) -> GroupRecord:
    members = session.scalars(
        select(GroupMemberRow)
        .where(GroupMemberRow.group_id == row.id)
        .order_by(GroupMemberRow.position)
    )
    return GroupRecord(
        id=row.id,
        name=row.name,
        owner=row.owner,
        definition=codec.from_json(row.definition),
        created_at=row.created_at,
        members=tuple(
            GroupMember(
                position=m.position,
                experiment_id=m.experiment_id,
                configuration=codec.from_json(m.configuration),
                seed=m.seed,
            )
            for m in members
        ),
    )
