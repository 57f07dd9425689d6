"""Result intake: each raw result is validated (and, with ``verify_results``, verified by
re-evaluation), stored once and counted in memory; a refused one sends its batch out again."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from pydantic import ValidationError

from core.spec import ExperimentSpec
from server.coordinator.dispatch import Dispatching
from server.coordinator.state import (
    Active,
    LastResults,
    best_of,
    highest,
)
from server.coordinator.trust import Sender
from server.execution.messages import BatchIds, BatchResult, EvaluationJob
from server.execution.result_arrays import TERMINATION_CODES
from server.execution.validate import (
    DecodedJSON,
    InvalidResult,
    claimed_job_id,
    validate_result,
)
from server.storage import (
    NotFound,
    ResultBatch,
)
from server.storage.records import VERIFICATION_FAILED
from server.storage.trust_records import UNAUTHENTICATED

log = logging.getLogger(__name__)
MAX_SIGNED_BYTES = 8 * 1024 * 1024  # a failed result's signature is checked up to this size


class ResultIntake(Dispatching):
    """Validates, verifies, stores and counts results."""

    def _complete_with(self, active: Active, last: LastResults, fitness: np.ndarray) -> bool:
        """Store ``last`` in its generation's boundary transaction (`GenerationBoundary`);
        False where that is not done, and nothing was written."""
        return False

    def _collect(self, timeout_s: float) -> None:
        for raw in self.executor.poll(timeout_s):
            self._accept(raw)

    def _accept(self, raw: object) -> None:
        job = self._job_of(raw)
        if job is None:
            log.warning("ignored a result for no known job")
            return
        try:
            result: BatchResult = validate_result(job, raw)
        except InvalidResult as error:
            # Only an authenticated sender's failure spends one of the batch's attempts: an
            # anonymous one could otherwise wear the batch out.
            who = self._sender(raw)
            if isinstance(who, str):
                self._reject(job, f"{error} ({who})", _claimed_worker(raw), spend_attempt=False)
            else:
                self._reject(job, str(error), who.name if who else _claimed_worker(raw))
            return
        # Who sent it, before anything it says is believed.
        sender = self._sender(raw)
        if isinstance(sender, str):
            self._reject(job, sender, _claimed_worker(raw), spend_attempt=False)
            return
        worker = result.worker
        if self._verifier is not None and isinstance(sender, Sender):
            verdict = self._verifier.check(job, result, lambda: self._record(job), sender)
            if verdict.refusal is not None:
                # No attempt is spent on a forgery: the batch's job is sent again as it is
                # (its true answer may still come), so forgeries cannot wear the batch out.
                self._reject(job, verdict.refusal, sender.name, spend_attempt=False)
                if verdict.refusal.startswith(VERIFICATION_FAILED):  # quarantined just now
                    self._recall(job.experiment_id, result.worker)
                    self._taint_found(job.experiment_id)
                return
            worker = sender.name
            if sender.identity_id is not None:
                self._note_unverified(job, result, verdict.verified, sender.identity_id)
        records = _batch_of(job, result)
        active = self._active.get(job.experiment_id)
        if active is not None:
            fitness = _completed_fitness(active, job, records)
            delivered = LastResults(job, records, worker)
            if fitness is not None and self._complete_with(active, delivered, fitness):
                return
            if fitness is None and self._hold(active, delivered):
                self._count(active, delivered, len(records))
                return
            self._flush(job.experiment_id)  # what is held is stored first, as it came first
        try:
            stored = self.storage.record_results(job.experiment_id, job.generation, records, worker)
        except NotFound:
            log.warning("result for a generation that does not exist: %s", job.job_id())
            return
        if active is not None:
            self._count(active, LastResults(job, records, worker), stored)
        self._event("stored", job)

    def _hold(self, active: Active, delivered: LastResults) -> bool:
        """Keep a valid result of the counted generation in memory, to be written with its
        generation's boundary (`write_behind_s`); False where it is stored at once: holding
        is off, the run stops at this generation, or this coordinator does not know every
        value of it stored so far, or knows one of these."""
        job = delivered.job
        if (
            self.config.write_behind_s <= 0
            or active.fitness is None
            or active.counted_generation != job.generation
            or active.state.generation != job.generation
            or active.state.stopped
            or not np.isnan(active.fitness[delivered.records.indices]).all()
        ):
            return False
        if not active.held:
            active.held_since = time.monotonic()
        active.held.append(delivered)
        return True

    def _count(self, active: Active, delivered: LastResults, stored: int) -> None:
        """Count a result of which ``stored`` values were stored (or held) just now."""
        job, records = delivered.job, delivered.records
        if active.counted_generation != job.generation:
            return
        active.evaluated += stored
        every_value = stored == len(records)
        if active.generation_best is not None:
            # Every value stored is verified or below one that is (see `_record`); where
            # another copy's values were kept instead, storage knows the highest.
            best = float(records.fitness.max())
            active.generation_best = max(active.generation_best, best) if every_value else None
        if not every_value:
            active.unverified_known = False  # which copy's values were kept: storage knows
        if active.fitness is not None:
            if every_value:
                active.fitness[records.indices] = records.fitness
            else:  # some values were stored by another copy: storage knows which
                active.fitness = None
        if active.evaluated < active.size:
            self._tidy(active, job.generation)

    def _flush(self, experiment_id: str) -> None:
        """Store the experiment's held results (each as `record_results` would have when it
        came), before anything reads its generation from storage."""
        active = self._active.get(experiment_id)
        if active is None or not active.held:
            return
        held, active.held = active.held, []
        for delivered in held:
            job, records = delivered.job, delivered.records
            try:
                stored = self.storage.record_results(
                    experiment_id, job.generation, records, delivered.worker
                )
            except NotFound:
                log.warning("result for a generation that does not exist: %s", job.job_id())
                stored = 0
            if stored < len(records) and active.counted_generation == job.generation:
                # Counted as held in full: another copy came first, storage knows which.
                active.evaluated -= len(records) - stored
                active.fitness = None
                active.generation_best = None
                active.unverified_known = False
            self._event("stored", job)

    def _flush_due(self) -> None:
        """Store the results held longer than `write_behind_s`."""
        now = time.monotonic()
        for experiment_id, active in list(self._active.items()):
            if active.held and now - active.held_since >= self.config.write_behind_s:
                self._flush(experiment_id)

    def _sender(self, raw: object) -> Sender | str | None:
        """Who sent ``raw`` (`trust.Identities`), why it is refused, or None where results
        are not checked (the server's own local processes)."""
        if self._verifier is None:
            return None
        if isinstance(raw, DecodedJSON) and raw.json_bytes > MAX_SIGNED_BYTES:
            return f"{UNAUTHENTICATED}: {raw.json_bytes} bytes is too large to be a result"
        return self._verifier.identities.authenticate(raw)

    def _reject(
        self, job: EvaluationJob, reason: str, worker: str | None, *, spend_attempt: bool = True
    ) -> None:
        """Count a refused result for the job's batch and send the batch out again at once:
        as a new attempt, or (``spend_attempt=False``) as the same job, which the executor
        leaves alone while it is still queued or running."""
        self.storage.record_rejected(
            job.experiment_id, job.generation, job.batch, reason, worker=worker
        )
        log.warning("rejected a result for %s: %s", job.job_id(), reason)
        self._redispatch_now(job, new_attempt=spend_attempt)

    def _recall(self, experiment_id: str, worker: str) -> None:
        """Send out again at once the experiment's batches a worker just quarantined is running
        now: their answers will be refused. (The queue decides who takes them; the deadline
        and the refusal still recover them if this look fails.)"""
        try:
            held = self.executor.jobs_held_by(worker)
        except Exception:
            log.warning("could not ask which jobs %r holds", worker, exc_info=True)
            return
        for job_id in held:
            job = self._jobs.get(job_id)
            if job is not None and job.experiment_id == experiment_id:
                log.warning("re-dispatching %s, held by quarantined %r", job_id, worker)
                self._redispatch_now(job)

    def _record(self, job: EvaluationJob) -> float | None:
        """The highest fitness stored so far in the job's experiment, through the job's
        generation: a claim that reaches it could become the best so far, so it is verified.

        Every stored value is verified or below a verified one (this is how they were
        admitted), so the record is a verified value. From memory while this coordinator
        evaluates the generation; from storage otherwise (infinity once the generation is
        complete: nothing of it can be stored any more, only spot checks apply). A value
        below the record that becomes its generation's best, or an elite, is verified at the
        boundary (`rollback.Rollbacks`) where it came from an identity.
        """
        active = self._active.get(job.experiment_id)
        if active is not None and active.counted_generation == job.generation:
            if active.generation_best is None:
                self._flush(job.experiment_id)
                active.generation_best = highest(
                    self.storage.get_fitness(job.experiment_id, job.generation)
                )
            return best_of(active.best_so_far, active.generation_best)
        try:
            experiment = self.storage.get_experiment(job.experiment_id)
            if experiment.current_generation > job.generation:
                return math.inf
            stored = self.storage.get_fitness(job.experiment_id, job.generation)
        except NotFound:
            return math.inf  # nothing can be stored for it
        return best_of(experiment.best_fitness, highest(stored))

    def _note_unverified(
        self, job: EvaluationJob, result: BatchResult, verified: tuple[int, ...], identity: str
    ) -> None:
        """Note which values an identity delivered that were not re-evaluated: if it is caught
        later, the generations holding them are computed again (`rollback`), and its best and
        elites among them are re-evaluated at the boundary. Written to storage before the
        generation is told to the GA (at once for a generation this coordinator does not
        count)."""
        checked = set(verified)
        unverified = [job.first_index + k for k in range(result.rows) if k not in checked]
        if not unverified:
            return
        active = self._active.get(job.experiment_id)
        if active is None or active.counted_generation != job.generation:
            entry = (job.batch, identity, len(unverified))
            self.storage.record_provenance(job.experiment_id, job.generation, [entry])
            return
        for index in unverified:
            active.unverified.setdefault(index, identity)
        key = (job.batch, identity)
        active.pending_provenance[key] = max(active.pending_provenance.get(key, 0), len(unverified))

    def _taint_found(self, experiment_id: str) -> None:
        """An identity was caught: the experiment is looked at now, and rolled back first if
        it stored results of the identity unverified."""
        active = self._active.get(experiment_id)
        if active is not None:
            active.next_check = 0.0
            active.next_storage_look = 0.0

    def _job_of(self, raw: object) -> EvaluationJob | None:
        """The job a raw result claims to answer, from memory or rebuilt from storage.

        The claim only selects what to validate against; validation decides.
        """
        key = claimed_job_id(raw)
        if key is None:
            return None
        job = self._jobs.get(key)
        if job is not None:
            return job
        assert isinstance(raw, dict)
        ids = BatchIds.model_validate(
            {name: raw[name] for name in BatchIds.model_fields if name in raw}
        )
        try:
            if ids.epoch != self.storage.rollback_epoch(ids.experiment_id):
                return None  # the chromosomes it answers were rolled back
            experiment = self.storage.get_experiment(ids.experiment_id)
            spec = ExperimentSpec.model_validate(experiment.spec)
            record = self.storage.get_generation(ids.experiment_id, ids.generation)
            tasks = self.storage.tasks_for_generation(ids.experiment_id, ids.generation)
        except (NotFound, ValidationError):
            return None
        task = next((t for t in tasks if t.batch == ids.batch), None)
        if task is None:
            return None
        chromosomes = self.storage.get_chromosomes(ids.experiment_id, ids.generation)
        job = self._job_for(task, spec.model_dump(mode="json"), record.seed, chromosomes, ids.epoch)
        return job.model_copy(update={"attempt": ids.attempt})


def _batch_of(job: EvaluationJob, result: BatchResult) -> ResultBatch:
    """The validated result as the batch of records storage is given."""
    c = result.columns()
    return ResultBatch(
        first_index=job.first_index,
        fitness=c.fitness,
        copy_fitness=c.copy_fitness,
        termination=c.termination,
        termination_step=c.termination_step,
        behaviour_share=c.behaviour_share,
        reasons=TERMINATION_CODES,
        behaviours=tuple(job.spec["organiser"]["behaviours"]),
    )


def _completed_fitness(
    active: Active, job: EvaluationJob, records: ResultBatch
) -> np.ndarray | None:
    """The fitness of the job's whole generation if these records are exactly what it lacks,
    as far as this coordinator stored it (None otherwise, or when it does not know)."""
    if (
        active.fitness is None
        or active.counted_generation != job.generation
        or active.state.generation != job.generation
        or active.state.stopped
    ):
        return None
    indices = records.indices
    if not np.isnan(active.fitness[indices]).all():
        return None
    fitness = active.fitness.copy()
    fitness[indices] = records.fitness
    if np.isnan(fitness).any():
        return None
    fitness.flags.writeable = False
    return fitness


def _claimed_worker(raw: object) -> str | None:
    worker = raw.get("worker") if isinstance(raw, dict) else None
    return worker if isinstance(worker, str) else None
