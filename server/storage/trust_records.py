"""Frozen records of worker identities, the results they delivered unverified, and the
rollbacks of experiments that used results of an identity later caught."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

#: How a rejection's reason starts when a result carries no valid identity (unsigned while
#: identities are in use, an unknown or revoked identity, a signature that does not match).
UNAUTHENTICATED = "unauthenticated"


@dataclass(frozen=True)
class WorkerIdentity:
    """A worker credential an operator issued (`umevo worker-token create`).

    ``secret`` signs the identity's results (the worker holds it too); ``verify_key`` keys the
    coordinator's draws of which results to re-evaluate and never leaves the database.
    ``verified_batches`` is the identity's record: batches whose re-evaluation agreed.
    """

    id: str
    name: str
    created_at: datetime
    secret: str = field(repr=False)
    verify_key: str = field(repr=False)
    verified_batches: int = 0
    revoked_at: datetime | None = None
    quarantined_at: datetime | None = None
    quarantine_reason: str | None = None

    @property
    def state(self) -> str:
        """ "revoked", "quarantined" or "active"."""
        if self.revoked_at is not None:
            return "revoked"
        if self.quarantined_at is not None:
            return "quarantined"
        return "active"


@dataclass(frozen=True)
class Taint:
    """The first generation of an experiment that stored results of a quarantined identity
    without re-evaluating them: from there on the run must be computed again."""

    generation: int
    identity: str  # the identity's name
    reason: str  # why it was quarantined


@dataclass(frozen=True)
class Rollback:
    """An experiment sent back to ``from_generation`` (its generations from there deleted and
    computed again) at ``reached_generation``, because ``identity`` was caught."""

    experiment_id: str
    epoch: int  # 1 for the first rollback of the experiment, 2 for the next, ...
    from_generation: int
    reached_generation: int
    identity: str
    reason: str
    created_at: datetime
    reopened: bool = False  # the experiment had completed, and was reopened for it
