"""The coordinator's shared state and bookkeeping (events, storage upkeep, ending an
experiment, building jobs); the jobs of the loop build on it (`dispatch`, `intake`,
`boundary`, `coordinator`)."""

from __future__ import annotations

import logging
import math
import socket
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np

from core.spec import ExperimentSpec
from server.coordinator.state import (
    Active,
    CoordinatorConfig,
)
from server.coordinator.trust import Identities, TrustSchedule
from server.coordinator.verify import SpotChecks, Verifier, warm_up
from server.events import experiment_event
from server.execution.base import Executor
from server.execution.messages import EvaluationJob
from server.storage import (
    Dispatch,
    ExperimentStatus,
    Storage,
    TaskKey,
    TaskRecord,
)

log = logging.getLogger(__name__)

#: How long a count of the running experiments sizes batches before it is counted again.
RUNNING_COUNT_TTL_S = 5.0


class CoordinatorBase:
    """State shared by the coordinator's parts, and their bookkeeping."""

    def __init__(
        self,
        storage: Storage,
        executor: Executor,
        config: CoordinatorConfig | None = None,
        owner: str | None = None,
        on_event: Callable[[str, EvaluationJob], None] | None = None,
        predecessors: Sequence[str] = (),
    ) -> None:
        """on_event, if given, hears "submitted" and "stored" for every job (for benchmarks).

        ``predecessors``: lease holder names of earlier coordinator processes that are
        provably gone (`identity.claim_identity`): their leases are taken over at the first
        step, and the batches they had out that no live worker holds are sent again at once.
        """
        self.storage = storage
        self.executor = executor
        self.config = config or CoordinatorConfig()
        self.owner = owner or f"{socket.gethostname()}:{uuid.uuid4().hex[:8]}"
        self._active: dict[str, Active] = {}
        self._running_count = (1, 0.0)  # (experiments running, monotonic expiry)
        self._jobs: dict[str, EvaluationJob] = {}
        self._recovered: set[str] = set()  # ids of lost jobs already sent again
        self._predecessors = tuple(predecessors)
        self._on_event = on_event
        self._waiting: list[str] = []
        self._next_scan = 0.0
        # Storage upkeep runs on its own thread (SQLite's checkpoint holds no GIL while it
        # copies and syncs), one at a time.
        self._upkeep = ThreadPoolExecutor(max_workers=1, thread_name_prefix="umevo-upkeep")
        self._upkeep_running: Future[None] | None = None
        self._upkeep_due = 0.0  # monotonic time from which the next upkeep may start
        self._verifier: Verifier | None = None
        if self.config.verify_results:
            self._verifier = Verifier(
                storage,
                SpotChecks(self.config.verify_rate),
                identities=Identities(storage, self.config.worker_auth),
                schedule=TrustSchedule(self.config.verify_probation, self.config.verify_rate),
            )
            warm_up()

    def _submit_all(self, jobs: Sequence[EvaluationJob]) -> None:
        """Submit the jobs, remembered, in one go where the executor can (`submit_many`:
        one Redis round trip for a generation's jobs), else one by one."""
        for job in jobs:
            self._jobs[job.job_id()] = job
        submit_many = getattr(self.executor, "submit_many", None)
        if submit_many is not None and len(jobs) > 1:
            submit_many(jobs)
        else:
            for job in jobs:
                self.executor.submit(job)
        for job in jobs:
            self._event("submitted", job)

    def _event(self, name: str, job: EvaluationJob) -> None:
        if self._on_event is not None:
            self._on_event(name, job)

    def _tidy(self, active: Active, generation: int) -> None:
        """Start storage's upkeep (`Storage.checkpoint`) in the background, at a quiet moment:
        when a result has freed its worker's core while others still compute, rather than
        inside the commits between two generations, when every worker waits. At most once
        per generation and per `upkeep_interval_s` (each checkpoint syncs the files, so fewer,
        larger ones cost less), and never while the previous one still runs."""
        now = time.monotonic()
        if active.tidied_generation == generation or now < self._upkeep_due:
            return
        active.tidied_generation = generation
        if self._upkeep_running is None or self._upkeep_running.done():
            self._upkeep_due = now + self.config.upkeep_interval_s
            self._upkeep_running = self._upkeep.submit(self._checkpoint)

    def _checkpoint(self, truncate: bool = False) -> None:
        try:
            self.storage.checkpoint(truncate=truncate)
        except Exception:  # upkeep only: the next generation tries again
            log.warning("storage checkpoint failed", exc_info=True)

    def _finish(
        self, experiment_id: str, status: ExperimentStatus, error: str | None = None
    ) -> None:
        record = self.storage.set_status(experiment_id, status, error=error)
        ended = experiment_id in self._active  # (a completed run may be finished twice)
        if ended and status in (ExperimentStatus.COMPLETED, ExperimentStatus.FAILED):
            best = record.best_fitness
            fields = {"error": error} if error else {"best": "-" if best is None else f"{best:.3f}"}
            experiment_event(str(status), experiment_id, record.current_generation, **fields)
        self._drop(experiment_id)
        if status.is_final and ended:  # its write-ahead log can go now (release_all waits)
            self._upkeep.submit(self._checkpoint, truncate=True)

    def _flush(self, experiment_id: str) -> None:
        """Store the results held back for the experiment (`intake.ResultIntake`)."""

    def _drop(self, experiment_id: str) -> None:
        self._flush(experiment_id)
        self._active.pop(experiment_id, None)
        if self._verifier is not None:
            self._verifier.forget(experiment_id)
        self.storage.release_lease(experiment_id, self.owner)
        self._forget_jobs(experiment_id)

    def _forget_jobs(self, experiment_id: str, through_generation: int | None = None) -> None:
        """Drop remembered jobs of the experiment (only up to a generation, if given)."""
        last = math.inf if through_generation is None else through_generation
        self._jobs = {
            k: j
            for k, j in self._jobs.items()
            if j.experiment_id != experiment_id or j.generation > last
        }
        self._recovered &= self._jobs.keys()

    def _chromosomes(self, experiment_id: str, active: Active, g: int) -> np.ndarray:
        """Generation g's stored chromosomes, read once per generation (they never change)."""
        if active.chromosomes is None or active.chromosomes_generation != g:
            active.chromosomes = self.storage.get_chromosomes(experiment_id, g)
            active.chromosomes_generation = g
        return active.chromosomes

    def _batch_size(self, population: int) -> int:
        """The configured size, or the population split over the experiment's share of the
        live workers: with E experiments running (on every coordinator) and W workers, each
        gets W / E of them, so a batch is ceil(population x E / W), at most the population
        (`benchmarks/scaling_sim.py`'s `Scenario.batch` with ``share_workers``). Fewer,
        larger jobs cost less overhead, and the results are the same for every split."""
        if self.config.batch_size is not None:
            return self.config.batch_size
        running = self._running_experiments()
        share = math.ceil(population * running / max(1, self.executor.parallelism()))
        return min(population, max(1, share))

    def _running_experiments(self) -> int:
        """How many experiments run now, on every coordinator of the database: counted at
        most every `RUNNING_COUNT_TTL_S` (a batch size is right for any count; it only
        sizes messages). Those this coordinator is about to take up (up to its cap) count
        too: when it starts a study, only the first of them is running yet."""
        now = time.monotonic()
        if now >= self._running_count[1]:
            page = self.storage.list_experiments(status=ExperimentStatus.RUNNING, limit=1)
            mine = len(self._active.keys() | set(self._waiting))
            if self.config.max_experiments is not None:
                mine = min(mine, self.config.max_experiments)
            self._running_count = (max(page.total, mine), now + RUNNING_COUNT_TTL_S)
        return self._running_count[0]

    def _job_for(
        self,
        task: TaskRecord,
        spec_json: dict[str, Any],
        seed: int,
        chromosomes: np.ndarray,
        epoch: int = 0,
    ) -> EvaluationJob:
        rows = chromosomes[task.first_index : task.stop_index]
        return EvaluationJob.build(
            experiment_id=task.experiment_id,
            generation=task.generation,
            batch=task.batch,
            first_index=task.first_index,
            attempt=task.attempts + 1,
            spec=spec_json,
            generation_seed=seed,
            chromosomes=rows,
            epoch=epoch,
        )

    def _timeout_s(self, spec: ExperimentSpec, chromosomes: int) -> float:
        robot_steps = chromosomes * spec.evaluation.copies * spec.evaluation.steps
        expected = robot_steps / self.config.assumed_robot_steps_per_s
        return max(self.config.task_timeout_s, 3.0 * expected)

    def _dispatch_of(self, job: EvaluationJob, spec: ExperimentSpec) -> Dispatch:
        """The job's task, its id and its deadline: the job's expected run time from now."""
        deadline = datetime.now(UTC) + timedelta(seconds=self._timeout_s(spec, job.n_chromosomes))
        job_id = job.job_id()
        log.debug("dispatching %s until %s", job_id, deadline)
        return Dispatch(TaskKey(job.experiment_id, job.generation, job.batch), job_id, deadline)
