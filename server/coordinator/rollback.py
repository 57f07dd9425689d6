"""Rollback: an experiment that used results of a worker identity later caught is sent back
to the first generation holding such results unverified, and goes on from there.

Every generation's chromosomes and fitness are stored, and the GA is a pure function of them
(`core.ga.tell`), so the GA state before generation g is rebuilt exactly by telling the GA
generations 0..g-1 again (`state_before`); from there the run is computed again with the
forger's results refused, and ends bit-identical to an honest run. The jobs of the new epoch
carry its number (`EvaluationJob.epoch`), so that a late result for the chromosomes rolled back
is ignored rather than stored against the new ones.

The boundary's part: before a generation is told to the GA, its best individual and its elites
(the individuals the GA carries unchanged into the next generation) that an identity delivered
unverified are re-evaluated here; a mismatch catches the identity (`IdentityCaught`) and the
generation is not completed. (A value that would become the experiment's record is checked
earlier, as it comes in: `verify`.)
"""

from __future__ import annotations

import logging
import time

import numpy as np

from core.evaluation.evaluate import evaluate
from core.rng import generation_seed
from core.search.protocol import search_for
from core.spec import ExperimentSpec
from server.coordinator.boundary import GenerationBoundary, Told
from server.coordinator.history import state_before
from server.coordinator.intake import LastResults
from server.coordinator.reopen import reopen_tainted
from server.coordinator.state import Active
from server.coordinator.trust import Sender
from server.storage import ExperimentRecord
from server.storage.records import VERIFICATION_FAILED

__all__ = ["IdentityCaught", "Rollbacks", "state_before"]

log = logging.getLogger(__name__)


class IdentityCaught(Exception):  # noqa: N818
    """An elite's stored fitness did not reproduce: its identity is quarantined."""


class Rollbacks(GenerationBoundary):
    """Checks elites at the boundary and rolls experiments back (module docstring)."""

    _reopened_version = -1  # the quarantine version `_reopen_caught` last acted on

    def _tell(
        self,
        experiment_id: str,
        active: Active,
        g: int,
        best_so_far: float | None,
        fitness: np.ndarray | None = None,
    ) -> Told:
        told = super()._tell(experiment_id, active, g, best_so_far, fitness)
        self._check_elites(experiment_id, active, g, told.fitness)
        self._write_provenance(experiment_id, active, g)
        return told

    def _write_provenance(self, experiment_id: str, active: Active, g: int) -> None:
        """Store who delivered generation g's values unverified, before they count: as noted
        in memory, or (a generation this coordinator did not see whole) every value of g an
        identity stored, as storage has them."""
        if self._verifier is None:
            return
        if active.unverified_known and active.counted_generation == g:
            entries = [(b, i, n) for (b, i), n in active.pending_provenance.items()]
        else:
            self._flush(experiment_id)
            identities = {i.name: i.id for i in self._verifier.identities.all()}
            counts: dict[str, int] = {}
            for individual in self.storage.get_individuals(experiment_id, g):
                identity = identities.get(individual.worker or "")
                if identity is not None:
                    counts[identity] = counts.get(identity, 0) + 1
            entries = [(-1, identity, n) for identity, n in counts.items()]
        verified = self._verifier.identities.take_verified()
        self.storage.record_provenance(experiment_id, g, entries, verified=verified)
        active.pending_provenance = {}

    def _complete_with(self, active: Active, last: LastResults, fitness: np.ndarray) -> bool:
        try:
            return super()._complete_with(active, last, fitness)
        except IdentityCaught:
            active.next_check = active.next_storage_look = 0.0  # roll back at the next look
            return False

    def _check_elites(
        self, experiment_id: str, active: Active, g: int, fitness: np.ndarray
    ) -> None:
        """Re-evaluate the best and the elites of generation g that an identity delivered
        unverified; raise `IdentityCaught` (the identity quarantined) if one does not
        reproduce."""
        if self._verifier is None:
            return
        elites = np.argsort(-fitness, kind="stable")[: active.search.carried(active.spec)]
        senders = self._unverified_senders(experiment_id, active, g, elites)
        if not senders:
            return
        indices = sorted(senders)
        chromosomes = self._chromosomes(experiment_id, active, g)[indices]
        started = time.thread_time()
        truth = evaluate(active.spec, chromosomes, generation_seed(active.spec.seed, g))
        self._verifier.cpu_s += time.thread_time() - started
        self._verifier.verified += len(indices)
        for k, index in enumerate(indices):
            if truth.fitness[k] == fitness[index]:
                active.unverified.pop(index, None)
                continue
            sender = senders[index]
            reason = (
                f"{VERIFICATION_FAILED}: elite {index} of generation {g} of {experiment_id}: "
                f"stored fitness={float(fitness[index])!r}, re-evaluating its chromosome "
                f"gives {float(truth.fitness[k])!r}"
            )
            tasks = self.storage.tasks_for_generation(experiment_id, g)
            batch = next((t.batch for t in tasks if t.first_index <= index < t.stop_index), 0)
            self._verifier.catch(sender, experiment_id, g, batch, reason)
            raise IdentityCaught(reason)

    def _unverified_senders(
        self, experiment_id: str, active: Active, g: int, elites: np.ndarray
    ) -> dict[int, Sender]:
        """The identities that delivered the given individuals of generation g unverified:
        from memory while this coordinator saw every result of g stored, else every elite
        stored by an identity (from storage) counts as unverified."""
        assert self._verifier is not None
        identities = self._verifier.identities
        if active.unverified_known and active.counted_generation == g:
            by_id = {i: active.unverified[i] for i in map(int, elites) if i in active.unverified}
            named = {i.id: i for i in identities.all()}
            return {
                index: Sender(named[identity].name, identity)
                for index, identity in by_id.items()
                if identity in named
            }
        self._flush(experiment_id)
        wanted = set(map(int, elites))
        senders = {}
        for individual in self.storage.get_individuals(experiment_id, g):
            if individual.index in wanted and individual.worker is not None:
                identity = identities.by_name(individual.worker)
                if identity is not None:
                    senders[individual.index] = Sender(identity.name, identity.id)
        return senders

    def _reopen_caught(self) -> None:
        """Reopen the completed experiments that used a caught identity's results unverified,
        whenever the quarantined identities changed (`reopen`; once at start as well)."""
        if self._verifier is None:
            return
        version = self._verifier.identities.refreshed_version()
        if version == self._reopened_version:
            return
        if reopen_tainted(self.storage):
            self._next_scan = 0.0  # pick them up at once
        self._reopened_version = version

    def _rolled_back(self, experiment: ExperimentRecord) -> ExperimentRecord:
        """The experiment as stored after rolling it back to its first generation that holds
        results of a quarantined identity unverified; as it is if there is none."""
        if self._verifier is None:
            return experiment
        version = self._verifier.identities.refreshed_version()
        active = self._active.get(experiment.id)
        if active is not None and active.taint_version == version:
            return experiment
        if active is not None:
            active.taint_version = version
            if active.counted_generation == active.state.generation:
                self._write_provenance(experiment.id, active, active.counted_generation)
        taint = self.storage.tainted_generation(experiment.id)
        if taint is None:
            return experiment
        start = min(taint.generation, experiment.current_generation)
        spec = ExperimentSpec.model_validate(experiment.spec)
        state, best = state_before(self.storage, experiment.id, spec, start)
        stored_state = search_for(spec).stored(state)
        reason = (
            f"worker identity {taint.identity!r} was caught ({taint.reason}); generations "
            f"{start} to {experiment.current_generation} used its results unverified and are "
            "computed again"
        )
        rollback = self.storage.roll_back(
            experiment.id, start, stored_state, best, taint.identity, reason
        )
        log.warning(
            "rolled %s back from generation %d to %d (epoch %d): %s",
            experiment.id,
            rollback.reached_generation,
            start,
            rollback.epoch,
            reason,
        )
        self._active.pop(experiment.id, None)  # the lease stays: it is loaded again at once
        self._forget_jobs(experiment.id)
        return self.storage.get_experiment(experiment.id)
