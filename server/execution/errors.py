"""Errors raised by the execution layer::

    ExecutionError
    └── InvalidResult    a worker's result the coordinator must refuse (``reason`` says why)

Workers are untrusted, so an ``InvalidResult`` is an expected outcome, not a bug: the
coordinator records the reason and dispatches the batch again.
"""

from __future__ import annotations

MAX_REASON_LENGTH = 500


class ExecutionError(Exception):
    """Base class of every error the execution layer raises on purpose."""


class InvalidResult(ExecutionError):  # noqa: N818 - the contract's name
    """A worker result that is malformed, inconsistent or answers another job."""

    def __init__(self, reason: str) -> None:
        if len(reason) > MAX_REASON_LENGTH:
            reason = reason[: MAX_REASON_LENGTH - 3] + "..."
        self.reason = reason
        super().__init__(reason)
