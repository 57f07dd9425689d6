"""Completed experiments that used results of a worker identity caught later are reopened.

A run that completed before one of its contributors was caught keeps, until then, values that
identity delivered unverified. Once any identity is quarantined (here or in another process:
`trust.Identities.quarantine_version` moves), every completed experiment whose provenance
names a quarantined identity is rolled back like a running one (`rollback`): to its first
generation holding such values, its GA state rebuilt from the generations before it, and
reopened (queued again, `Storage.roll_back(reopen=True)`), so that a coordinator computes
the rest with the identity's results refused and the run completes again, bit-identical to an
honest one. The rollback is recorded as ``reopened``, shown by `GET /experiments/{id}` and the
dashboard.
"""

from __future__ import annotations

import logging

from core.search.protocol import search_for
from core.spec import ExperimentSpec
from server.coordinator.history import state_before
from server.storage import Storage
from server.storage.errors import Conflict
from server.storage.trust_records import Rollback

log = logging.getLogger(__name__)

#: Completed experiments reopened per look (the rest at the next quarantine's look or
#: the next start of a coordinator: each look sees those still tainted first).
REOPEN_PER_LOOK = 100


def reopen_tainted(storage: Storage, *, limit: int = REOPEN_PER_LOOK) -> list[Rollback]:
    """Roll back and reopen every completed experiment that used results of a quarantined
    identity unverified (at most ``limit``); the rollbacks made."""
    made = []
    for experiment_id in storage.tainted_completed(limit=limit):
        taint = storage.tainted_generation(experiment_id)
        if taint is None:  # another coordinator reopened it meanwhile
            continue
        experiment = storage.get_experiment(experiment_id)
        start = min(taint.generation, experiment.current_generation)
        spec = ExperimentSpec.model_validate(experiment.spec)
        state, best = state_before(storage, experiment_id, spec, start)
        stored = search_for(spec).stored(state)
        reason = (
            f"worker identity {taint.identity!r} was caught ({taint.reason}) after the "
            f"experiment completed; generations {start} to {experiment.current_generation} "
            "used its results unverified: the experiment is reopened and they are computed "
            "again"
        )
        try:
            rollback = storage.roll_back(
                experiment_id, start, stored, best, taint.identity, reason, reopen=True
            )
        except Conflict:  # no longer completed (extended, deleted, another's rollback)
            continue
        log.warning(
            "reopened completed %s from generation %d (it had reached %d): %s",
            experiment_id,
            start,
            rollback.reached_generation,
            reason,
        )
        made.append(rollback)
    return made
