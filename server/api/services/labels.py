"""Tagging, noting, archiving and deleting experiments."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from server.api.group_schemas import DeletedOut, LabelsIn, LabelsOut
from server.api.services.experiments import check_owner
from server.errors import InvalidRequest
from server.specs.problems import describe_validation_errors
from server.storage.base import Storage
from server.storage.group_records import ExperimentLabels


def labels_out(labels: ExperimentLabels) -> LabelsOut:
    return LabelsOut(
        id=labels.experiment_id,
        tags=list(labels.tags),
        note=labels.note,
        archived=labels.archived,
        archived_at=labels.archived_at,
        group_id=labels.group_id,
    )


def parse_labels(body: Any) -> LabelsIn:
    """The PATCH body as :class:`LabelsIn`; a 422 naming each wrong field otherwise."""
    try:
        return LabelsIn.model_validate(body)
    except ValidationError as exc:
        items = [
            item.model_copy(
                update={"message": item.message.replace("is not a spec field", "is not a label")}
            )
            for item in describe_validation_errors(exc.errors(), LabelsIn)
        ]
        raise InvalidRequest(items[0].message, items=items) from None


def update(storage: Storage, experiment_id: str, body: Any, actor: str) -> LabelsOut:
    """Apply a PATCH's label changes in one transaction (its owner or the administrator)."""
    wanted = parse_labels(body)
    check_owner(storage.get_experiment(experiment_id), actor, "label")
    labels = storage.update_labels(
        experiment_id,
        add_tags=wanted.add_tags,
        remove_tags=wanted.remove_tags,
        note=wanted.note,
        archived=wanted.archived,
    )
    return labels_out(labels)


def delete(storage: Storage, experiment_id: str, actor: str) -> DeletedOut:
    """Delete a final experiment and every row of it (its owner or the administrator)."""
    check_owner(storage.get_experiment(experiment_id), actor, "delete")
    rows = storage.delete_experiment(experiment_id)
    return DeletedOut(id=experiment_id, rows=rows)
