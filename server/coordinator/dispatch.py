"""Dispatch and recovery: sending out pending and overdue batches, re-sending those whose
worker is gone or whose result was refused, and taking over a dead predecessor's leases."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta

from server.coordinator.base import CoordinatorBase
from server.coordinator.state import (
    Active,
    answered,
)
from server.execution.messages import EvaluationJob
from server.storage import (
    Dispatch,
    ExperimentStatus,
    GenerationRecord,
    TaskRecord,
    TaskState,
)

log = logging.getLogger(__name__)


class Dispatching(CoordinatorBase):
    """Sends batches out and recovers lost ones."""

    def _take_over(self) -> None:
        """Take the leases of this deployment's earlier, dead processes at once rather than
        wait them out, and make their batches that nothing will answer due now (a local
        pool died with its process; an RQ job stays out while a live worker holds it)."""
        taken = self.storage.take_over_leases(
            self._predecessors, self.owner, self.config.lease_ttl_s
        )
        self._predecessors = ()
        now = datetime.now(UTC)
        for experiment_id in taken:
            log.warning("took over the lease of %s from a previous process", experiment_id)
            experiment = self.storage.get_experiment(experiment_id)
            tasks = {
                t.job_id: t
                for t in self.storage.tasks_for_generation(
                    experiment_id, experiment.current_generation
                )
                if t.state == TaskState.DISPATCHED and t.job_id is not None
            }
            for job_id in self.executor.lost(list(tasks)):
                self.storage.extend_deadline(tasks[job_id].key, job_id, now)

    def _dispatch(self, experiment_id: str, active: Active, generation: GenerationRecord) -> bool:
        """Send out pending and overdue batches; False if the experiment had to be failed."""
        g = generation.generation
        now = datetime.now(UTC)
        tasks = [
            task
            for task in self.storage.pending_or_expired_tasks(experiment_id, g, now)
            if not self._still_queued(task, active, now)
        ]
        if tasks:
            worn_out = [t for t in tasks if t.attempts >= self.config.max_attempts]
            if worn_out:
                task = worn_out[0]
                self._finish(
                    experiment_id,
                    ExperimentStatus.FAILED,
                    f"batch {task.batch} of generation {g} failed {task.attempts} times; see "
                    "the rejected results of this experiment and the worker logs",
                )
                return False
            chromosomes = self._chromosomes(experiment_id, active, g)
            jobs = [
                self._job_for(t, active.spec_json, generation.seed, chromosomes, active.epoch)
                for t in tasks
            ]
            self._send(jobs, active)
        self._recover_lost(experiment_id, active, g)
        return True

    def _recover_lost(self, experiment_id: str, active: Active, g: int) -> None:
        """Send out again at once, as a new attempt, each batch of generation g whose job will
        never be answered: its worker's heartbeat lapsed (`Executor.lost`), rather than wait
        for its deadline. A batch whose worker is alive is left alone however slow it is,
        and a late answer from a worker thought dead is stored or ignored as any other."""
        candidates = [
            job_id
            for job_id, job in self._jobs.items()
            if job.experiment_id == experiment_id
            and job.generation == g
            and job_id not in self._recovered
            and not answered(active, job)
        ]
        if not candidates:
            return
        try:
            lost = self.executor.lost(candidates)
        except Exception:  # the deadline still recovers them
            log.warning("could not ask which jobs are lost", exc_info=True)
            return
        for job_id in lost:
            self._recovered.add(job_id)
            log.warning("re-dispatching %s now: its worker is gone", job_id)
            self._redispatch_now(self._jobs[job_id])

    def _send(self, jobs: Sequence[EvaluationJob], active: Active) -> None:
        """Submit the jobs, then record in storage, in one transaction, that each task waits
        on its job until a deadline. A crash in between costs at most a duplicate run: the
        task stays due and goes out again, and a result is stored whichever job brings it."""
        self._submit_all(jobs)
        dispatches = [self._dispatch_of(job, active.spec) for job in jobs]
        self.storage.mark_jobs_dispatched(dispatches)
        active.hold_deadlines(dispatches)

    def _still_queued(self, task: TaskRecord, active: Active, now: datetime) -> bool:
        """An overdue batch whose job has not even started waits in a backlog, not lost:
        give it a new deadline instead of sending a duplicate (and spending an attempt)."""
        if task.job_id is None or task.state != TaskState.DISPATCHED:
            return False
        if not self.executor.is_waiting(task.job_id):
            return False
        timeout_s = self._timeout_s(active.spec, task.stop_index - task.first_index)
        dispatch = Dispatch(task.key, task.job_id, now + timedelta(seconds=timeout_s))
        if not self.storage.extend_deadline(dispatch.key, dispatch.job_id, dispatch.deadline):
            return False
        active.hold_deadlines([dispatch])
        return True

    def _redispatch_now(self, job: EvaluationJob, new_attempt: bool = True) -> None:
        """A rejected batch goes out again at once, as a new attempt (bounded by max_attempts),
        or as the same job (``new_attempt=False``: nothing spent, and a no-op while the job is
        still queued or running)."""
        self._flush(job.experiment_id)  # a batch whose result is held is not sent again
        task = next(
            (
                t
                for t in self.storage.tasks_for_generation(job.experiment_id, job.generation)
                if t.batch == job.batch
            ),
            None,
        )
        if task is None or task.job_id != job.job_id() or task.state == TaskState.DONE:
            return  # the deadline path (or a newer attempt already out) takes care of it
        active = self._active.get(job.experiment_id)
        if active is None:
            return
        if not new_attempt:
            self.executor.submit(job)
            self._event("submitted", job)
        elif task.attempts < self.config.max_attempts:
            self._send([job.model_copy(update={"attempt": task.attempts + 1})], active)
