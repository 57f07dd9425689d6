"""More generations for a stored experiment: the one rule the API's `POST /experiments/{id}/extend`,
`umevo extend` and `umevo run SPEC --resume --generations N` share.

The GA's state after generation g depends on the spec and seed only, never on how many
generations the spec asks for (that number only decides when `tell` stops), so a run extended
from M to N generations continues exactly as a run asked for N from the start would have gone
on: the stored spec then says N, which is the truth about every stored generation. The one
exception is a run that a fitness threshold ended: a run asked for N generations would have
stopped there too, so it is refused.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from core.ga.algorithm import StopReason
from core.search.protocol import state_from_dict
from core.spec import ExperimentSpec
from server.errors import ConflictError, InvalidRequest
from server.events import experiment_event
from server.specs.problems import describe_validation_errors
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, ExperimentStatus

EXTENDABLE = (ExperimentStatus.COMPLETED, ExperimentStatus.CANCELLED, ExperimentStatus.PAUSED)


def stored_generations(record: ExperimentRecord) -> int:
    """The total number of generations the stored spec asks for."""
    ga: Any = record.spec.get("ga") or {}
    return int(ga["generations"])


def extended_spec(record: ExperimentRecord, generations: int) -> dict[str, Any]:
    """The stored spec asking for ``generations`` in all, validated (InvalidRequest naming
    ``ga.generations`` if the spec's bounds refuse it)."""
    spec = dict(record.spec)
    spec["ga"] = {**dict(record.spec["ga"]), "generations": generations}
    try:
        return ExperimentSpec.model_validate(spec).model_dump(mode="json")
    except ValidationError as exc:
        items = describe_validation_errors([dict(e) for e in exc.errors()])
        raise InvalidRequest(items[0].message, items=items) from None


def check_extendable(record: ExperimentRecord, generations: int) -> None:
    """Raise ConflictError (409) unless ``record`` may be given ``generations`` in all."""
    current = stored_generations(record)
    where = f"experiment {record.id!r} ({record.status}, {record.current_generation}/{current})"
    if record.status not in EXTENDABLE:
        fix = (
            "pause it first (POST /experiments/{id}/pause, umevo pause), or wait until it ends"
            if record.status in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING)
            else "submit a new experiment"
        )
        raise ConflictError(
            f"{where} cannot be extended: only a completed, cancelled or paused experiment can",
            field="status",
            value=str(record.status),
            fix=fix,
        )
    if generations <= current:
        raise ConflictError(
            f"{where} already asks for {current} generations; generations={generations} must "
            "be more",
            field="generations",
            value=generations,
            fix=f"ask for more than {current} generations in all",
        )
    state = None if record.ga_state is None else state_from_dict(record.ga_state)
    if state is not None and state.stop_reason == StopReason.THRESHOLD:
        threshold = record.spec["ga"].get("fitness_threshold")
        raise ConflictError(
            f"{where} ended at generation {state.generation - 1} because its best fitness "
            f"{state.best_fitness} reached ga.fitness_threshold={threshold}; a run asking for "
            f"{generations} generations from the start would have stopped there too",
            field="ga.fitness_threshold",
            value=threshold,
            fix="submit a new experiment with a higher (or no) ga.fitness_threshold",
        )


def reopened_state(record: ExperimentRecord) -> dict[str, Any] | None:
    """The stored GA state, no longer stopped by its generation count (its parents as stored:
    None means the coordinator reads them back from the last complete generation)."""
    if record.ga_state is None:
        return None
    state = {**record.ga_state, "stopped": False, "stop_reason": None}
    state_from_dict(state)  # ValueError if what is stored is malformed
    return state


def extend(
    storage: Storage,
    record: ExperimentRecord,
    generations: int,
    status: ExperimentStatus = ExperimentStatus.RUNNING,
) -> ExperimentRecord:
    """Give ``record`` ``generations`` generations in all and set it to ``status``
    (running, or paused for a paused one): checked, then one storage write."""
    check_extendable(record, generations)
    spec = extended_spec(record, generations)
    before = stored_generations(record)
    extended = storage.extend_experiment(
        record.id,
        expected_spec=record.spec,
        spec=spec,
        ga_state=reopened_state(record),
        status=status,
    )
    experiment_event(
        "extended",
        record.id,
        record.current_generation,
        generations=f"{before}->{generations}",
        status=str(extended.status),
    )
    return extended
