"""Structured experiment events in the server's log: one line each, ``experiment EVENT
id=ID generation=G`` and any further ``key=value`` pairs, on the ``umevo.events`` logger.

EVENT is one of `EVENTS`. ``generation`` is the experiment's next generation to start (its
completed generations) when the event happened. `umevo serve` shows the ``umevo.*`` loggers at
INFO (docs/API.md, "Server log")."""

from __future__ import annotations

import logging

log = logging.getLogger("umevo.events")

EVENTS = (
    "submitted",
    "started",
    "paused",
    "resumed",
    "cancelled",
    "completed",
    "failed",
    "extended",
)


def experiment_event(event: str, experiment_id: str, generation: int, **fields: object) -> None:
    """Log one experiment event; ``fields`` are appended as ``key=value`` (a value holding a
    space is quoted)."""
    if event not in EVENTS:
        raise ValueError(f"event {event!r} is not one of {EVENTS}")
    extra = "".join(f" {key}={_value(value)}" for key, value in fields.items())
    log.info("experiment %s id=%s generation=%d%s", event, experiment_id, generation, extra)


def _value(value: object) -> str:
    text = str(value)
    if not text or any(c.isspace() or c in '"=' for c in text):
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return text
