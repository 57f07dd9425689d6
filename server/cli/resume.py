"""`umevo run SPEC --resume`: find the stored experiment SPEC started in this data directory,
check that it is the same spec, and make it ready to run again (resumed, or extended to more
generations); and what an interrupted run prints so that a person can go on."""

from __future__ import annotations

import shlex
from collections.abc import Iterator, Mapping
from typing import Any

from core.spec import ExperimentSpec
from server.errors import UmevoError
from server.events import experiment_event
from server.extension import extend, stored_generations
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, ExperimentStatus

PAGE = 200


class ResumeRefused(Exception):  # noqa: N818 (reads as what happened, like InvalidRequest)
    """`--resume` cannot go on with the stored experiment; the message says why and what to do
    (the CLI exits 2)."""


def go_on_command(spec_path: str, generations: int | None) -> str:
    """The exact command that continues a run of ``spec_path``."""
    command = f"umevo run {shlex.quote(spec_path)} --resume"
    return command if generations is None else f"{command} --generations {generations}"


def stored_range(record: ExperimentRecord) -> str:
    """What is stored, in a person's words: 'generations 0..k' or 'no generation yet'."""
    done = record.current_generation
    if done == 0:
        return "no complete generation yet"
    return "generation 0" if done == 1 else f"generations 0..{done - 1}"


def latest_named(storage: Storage, name: str) -> ExperimentRecord | None:
    """The newest stored experiment called ``name``, or None."""
    return next((r for r in _all(storage) if r.name == name), None)


def _all(storage: Storage) -> Iterator[ExperimentRecord]:
    offset = 0
    while True:
        page = storage.list_experiments(limit=PAGE, offset=offset)
        yield from page.items
        offset += len(page.items)
        if not page.items or offset >= page.total:
            return


def differing_fields(stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> list[str]:
    """Dotted fields whose values differ, each 'field (stored X, SPEC Y)'; ga.generations is
    left out (--resume may extend it)."""
    flat_stored, flat_wanted = dict(_flatten(stored)), dict(_flatten(wanted))
    out = []
    for key in sorted(flat_stored.keys() | flat_wanted.keys()):
        if key == "ga.generations":
            continue
        a, b = flat_stored.get(key, "(absent)"), flat_wanted.get(key, "(absent)")
        if a != b:
            out.append(f"{key} (stored {_short(a)}, SPEC {_short(b)})")
    return out


def _flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, Mapping) and value:
        for key, item in value.items():
            yield from _flatten(item, f"{prefix}.{key}" if prefix else str(key))
    else:
        yield prefix, value


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def resume_target(
    storage: Storage, spec: ExperimentSpec, spec_path: str, explicit_generations: bool
) -> ExperimentRecord:
    """The stored experiment ``spec`` names, made ready for this process to drive: resumed
    if paused, extended if ``spec`` asks for more generations than it stored. Raises
    ResumeRefused naming the reason and the way on."""
    record = latest_named(storage, spec.name)
    if record is None:
        raise ResumeRefused(
            f"no experiment named {spec.name!r} is stored in this data directory; run "
            f"'umevo run {shlex.quote(spec_path)}' without --resume to start it (or set "
            "UMEVO_DATA_DIR to the folder of the interrupted run)"
        )
    wanted = spec.model_dump(mode="json")
    differences = differing_fields(record.spec, wanted)
    if differences:
        raise ResumeRefused(
            f"{spec_path} is not the spec of the stored experiment {record.id} ({spec.name!r}): "
            f"it differs in {'; '.join(differences)}. Resume it with its own spec, or run "
            "without --resume to start a new experiment"
        )
    want, have = spec.ga.generations, stored_generations(record)
    where = f"experiment {record.id} ({record.status}, {record.current_generation}/{have})"
    if want < have:
        source = "--generations" if explicit_generations else f"{spec_path}'s ga.generations"
        raise ResumeRefused(
            f"{source} asks for {want} generations but the stored {where} asks for {have}; "
            f"a stored experiment is only ever given more: ask for {have} or more"
        )
    if record.status == ExperimentStatus.FAILED:
        raise ResumeRefused(
            f"the stored {where} failed ({record.error or 'no error recorded'}); run without "
            "--resume to start a new experiment"
        )
    if want > have:
        if record.status in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING):
            raise ResumeRefused(
                f"the stored {where} is still {record.status}: resume it with "
                f"{have} generations first, or pause it, then extend it"
            )
        try:
            return extend(storage, record, want)
        except UmevoError as exc:
            raise ResumeRefused(f"{exc.message}; {exc.fix}" if exc.fix else exc.message) from None
    if record.status == ExperimentStatus.CANCELLED:
        raise ResumeRefused(
            f"the stored {where} was cancelled; give it more generations to go on "
            f"({go_on_command(spec_path, have + 1)} or more)"
        )
    if record.status == ExperimentStatus.PAUSED:
        resumed = storage.set_status(record.id, ExperimentStatus.RUNNING)
        experiment_event("resumed", record.id, resumed.current_generation, by="umevo run")
        return resumed
    return record  # queued or running (left by a process that ended), or completed
