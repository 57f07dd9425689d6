"""Tags, notes and archiving of experiments, and deleting one experiment whole."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import delete, exists, func, select
from sqlalchemy.orm import Session

from server.storage import codec
from server.storage.errors import Conflict, InvalidArgument
from server.storage.group_records import (
    MAX_NOTE_CHARS,
    MAX_TAGS,
    ExperimentLabels,
    check_tag,
)
from server.storage.models import (
    Base,
    ExperimentRow,
    GroupMemberRow,
    GroupRow,
    LabelRow,
    TagRow,
)
from server.storage.records import ExperimentStatus
from server.storage.retry import retrying
from server.storage.sql._base import SqlBase, experiment_row


def label_filters(archived: bool | None, tag: str | None, group_id: str | None) -> list[Any]:
    """SQL conditions on ``ExperimentRow`` for ``list_experiments``' label filters."""
    conditions: list[Any] = []
    if archived is not None:
        is_archived = exists().where(
            LabelRow.experiment_id == ExperimentRow.id, LabelRow.archived_at.is_not(None)
        )
        conditions.append(is_archived if archived else ~is_archived)
    if tag is not None:
        conditions.append(
            exists().where(TagRow.experiment_id == ExperimentRow.id, TagRow.tag == check_tag(tag))
        )
    if group_id is not None:
        conditions.append(
            exists().where(
                GroupMemberRow.experiment_id == ExperimentRow.id,
                GroupMemberRow.group_id == group_id,
            )
        )
    return conditions


def experiment_tables() -> list[Any]:
    """Every table holding rows of an experiment (an ``experiment_id`` column), children
    before parents, then ``experiments`` itself: what deleting an experiment empties. A table
    added to the models later is included without a change here."""
    tables = [
        table
        for table in reversed(Base.metadata.sorted_tables)
        if "experiment_id" in table.c and table.name != "experiments"
    ]
    return [*tables, ExperimentRow.__table__]


class LabelsMixin(SqlBase):
    """Tags, notes, archiving and deletion."""

    @retrying
    def labels(self, experiment_ids: Sequence[str]) -> dict[str, ExperimentLabels]:
        ids = list(dict.fromkeys(experiment_ids))
        if not ids:
            return {}
        with self._read() as session:
            return _labels(session, ids)

    def update_labels(
        self,
        experiment_id: str,
        *,
        add_tags: Sequence[str] = (),
        remove_tags: Sequence[str] = (),
        note: str | None = None,
        archived: bool | None = None,
    ) -> ExperimentLabels:
        added = [check_tag(tag) for tag in add_tags]
        removed = [check_tag(tag) for tag in remove_tags]
        if note is not None:
            codec.check_text(note, "note", MAX_NOTE_CHARS, allow_empty=True)
        return self._update_labels(experiment_id, added, removed, note, archived)

    @retrying
    def _update_labels(
        self,
        experiment_id: str,
        added: list[str],
        removed: list[str],
        note: str | None,
        archived: bool | None,
    ) -> ExperimentLabels:
        with self._write() as session:
            experiment_row(session, experiment_id, lock=True)
            if removed:
                session.execute(
                    delete(TagRow).where(
                        TagRow.experiment_id == experiment_id, TagRow.tag.in_(removed)
                    )
                )
            for tag in dict.fromkeys(added):
                self._insert_ignore(session, TagRow, {"experiment_id": experiment_id, "tag": tag})
            count = session.scalar(
                select(func.count()).where(TagRow.experiment_id == experiment_id)
            )
            if (count or 0) > MAX_TAGS:
                raise InvalidArgument(
                    f"experiment {experiment_id!r} would have {count} tags; the limit is "
                    f"{MAX_TAGS}: remove some first"
                )
            if note is not None or archived is not None:
                row = session.get(LabelRow, experiment_id)
                if row is None:
                    row = LabelRow(experiment_id=experiment_id)
                    session.add(row)
                if note is not None:
                    row.note = note or None
                if archived is not None and archived != (row.archived_at is not None):
                    row.archived_at = self._now() if archived else None
            session.flush()
            return _labels(session, [experiment_id])[experiment_id]

    @retrying
    def delete_experiment(self, experiment_id: str) -> dict[str, int]:
        with self._write() as session:
            row = experiment_row(session, experiment_id, lock=True)
            status = ExperimentStatus(row.status)
            if not status.is_final:
                raise Conflict(
                    f"experiment {experiment_id!r} is {status.value}: only a completed, "
                    "cancelled or failed experiment can be deleted; cancel it first"
                )
            groups = session.scalars(
                select(GroupMemberRow.group_id).where(GroupMemberRow.experiment_id == experiment_id)
            ).all()
            removed: dict[str, int] = {}
            for table in experiment_tables():
                key = table.c.id if table.name == "experiments" else table.c.experiment_id
                result = session.connection().execute(delete(table).where(key == experiment_id))
                removed[table.name] = result.rowcount
            for group_id in groups:  # a group without members goes with its last one
                left = session.scalar(
                    select(func.count()).where(GroupMemberRow.group_id == group_id)
                )
                if not left:
                    session.execute(delete(GroupRow).where(GroupRow.id == group_id))
                    removed["experiment_groups"] = removed.get("experiment_groups", 0) + 1
            return removed


def _labels(session: Session, ids: list[str]) -> dict[str, ExperimentLabels]:
    tags: dict[str, list[str]] = {experiment_id: [] for experiment_id in ids}
    for experiment_id, tag in session.execute(
        select(TagRow.experiment_id, TagRow.tag)
        .where(TagRow.experiment_id.in_(ids))
        .order_by(TagRow.experiment_id, TagRow.tag)
    ):
        tags[experiment_id].append(tag)
    notes = {
        row.experiment_id: row
        for row in session.scalars(select(LabelRow).where(LabelRow.experiment_id.in_(ids)))
    }
    groups: dict[str, str] = {
        experiment_id: group_id
        for experiment_id, group_id in session.execute(
            select(GroupMemberRow.experiment_id, GroupMemberRow.group_id).where(
                GroupMemberRow.experiment_id.in_(ids)
            )
        )
    }
    out = {}
    for experiment_id in ids:
        label = notes.get(experiment_id)
        out[experiment_id] = ExperimentLabels(
            experiment_id=experiment_id,
            tags=tuple(tags[experiment_id]),
            note=None if label is None else label.note,
            archived_at=None if label is None else label.archived_at,
            group_id=groups.get(experiment_id),
        )
    return out
