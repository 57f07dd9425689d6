"""One coordinator loop: ask -> persist chromosomes -> dispatch batches -> collect and
validate results -> persist fitness -> tell -> persist GA state -> next generation.

Every step reads what it needs from storage and writes idempotently, so the loop can be
killed at any point and resumed by any coordinator (a lease in the database makes sure only
one advances an experiment at a time). A job whose worker's heartbeat lapsed is re-dispatched
at once (`Executor.lost`); any other lost job (Redis lost it, say) when its deadline passes;
late or duplicated results are ignored by the storage.

Storage is the truth, read sparingly: a result is validated and stored (one write) and
counted in memory; the experiment is looked at again when the count says its generation is
complete, or every `check_interval_s`. The boundary between two generations is one write:
completing g and starting g + 1 with its tasks marked dispatched, before its jobs are
submitted. What the coordinator stored itself (chromosomes from `ask`, fitness it stored
every value of) is not read back. Storage upkeep (SQLite checkpoints) runs on a thread of
its own, while workers compute.

With ``verify_results`` (on for RQ workers, whose results anyone who can write to Redis could
forge), a valid result is also checked by re-evaluation before it counts (`verify.Verifier`):
its best individual whenever that reaches the experiment's highest stored fitness, and spot
checks. A disproved batch is rejected whole and its worker quarantined for the experiment.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import socket
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from pydantic import ValidationError

from core.evaluation.organiser import genome_layout
from core.evolution import ask_spec
from core.ga import GAState, initial_state, tell
from core.rng import generation_seed
from core.spec import ExperimentSpec
from server.coordinator.verify import DEFAULT_RATE, SpotChecks, Verifier, warm_up
from server.execution.base import Executor
from server.execution.messages import BatchIds, BatchResult, EvaluationJob
from server.execution.validate import InvalidResult, claimed_job_id, validate_result
from server.storage import (
    BestSoFar,
    Dispatch,
    EvaluationRecord,
    ExperimentRecord,
    ExperimentStatus,
    GenerationRecord,
    GenerationStats,
    IncompleteGeneration,
    InvalidTransition,
    NextGeneration,
    NotFound,
    Storage,
    TaskKey,
    TaskRecord,
    TaskState,
    batch_bounds,
)
from server.storage.records import VERIFICATION_FAILED

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CoordinatorConfig:
    batch_size: int | None = None  # chromosomes per job; None: one job per worker available
    task_timeout_s: float = 6.0  # the least time a job gets before it is re-dispatched
    lease_ttl_s: float = 15.0
    poll_interval_s: float = 0.05
    max_attempts: int = 5  # dispatches of one batch before the experiment is failed
    check_interval_s: float = 0.25  # look at storage this often even without new results
    assumed_robot_steps_per_s: float = 1.0e6  # per worker, to stretch deadlines of big jobs
    upkeep_interval_s: float = 1.0  # storage checkpoints at most this often
    # Re-evaluate claims before they count (for workers that are not this server's own
    # processes): every would-be best so far, and spot checks at this rate (`verify`).
    verify_results: bool = False
    verify_rate: float = DEFAULT_RATE


@dataclass
class _Active:
    """What the coordinator keeps in memory about an experiment it holds the lease for.

    Only a cache: everything here can be rebuilt from storage at any time.
    """

    spec: ExperimentSpec
    state: GAState
    spec_json: dict[str, Any] = field(default_factory=dict)  # spec.model_dump(mode="json")
    generation_started: float = field(default_factory=time.perf_counter)
    next_check: float = 0.0  # monotonic time of the next look even without results
    lease_renew_at: float = 0.0  # monotonic time at which to extend the lease
    # Of the generation under evaluation, as last read from storage plus what this
    # coordinator stored since: when evaluated reaches size, it is time for a look.
    counted_generation: int = -1
    evaluated: int = 0
    size: int = 0
    # The fitness this coordinator stored for that generation (NaN where it stored none); None
    # once a result was only partly stored (another copy came first): then storage is read.
    fitness: np.ndarray | None = None
    tidied_generation: int = -1  # the generation during which storage was last checkpointed
    # The chromosomes of one generation as stored (immutable once stored): read once, or kept
    # from `ask` when this coordinator stored them.
    chromosomes_generation: int = -1
    chromosomes: np.ndarray | None = None
    # For verification: the experiment's best fitness before the generation under
    # evaluation, and the highest fitness stored in that generation (None: not known, read
    # it from storage). A claim that reaches the higher of the two is re-evaluated.
    best_so_far: float | None = None
    generation_best: float | None = None

    def looks_complete(self) -> bool:
        return self.counted_generation == self.state.generation and self.evaluated >= self.size

    def count(self, generation: int, evaluated: int, size: int) -> None:
        """Count the results of a generation from what storage holds of it now (the fitness
        stored so far is kept if it is the generation already counted)."""
        if generation != self.counted_generation:
            self.fitness = np.full(size, np.nan)
            self.generation_best = -math.inf if evaluated == 0 else None
        self.counted_generation, self.evaluated, self.size = generation, evaluated, size

    def stored_fitness(self) -> np.ndarray | None:
        """The counted generation's fitness if this coordinator stored every value of it."""
        if self.fitness is None or np.isnan(self.fitness).any():
            return None
        fitness = self.fitness.copy()
        fitness.flags.writeable = False
        return fitness


@dataclass(frozen=True)
class _Told:
    """Generation ``generation`` told to the GA: the new state, and what completing it stores
    (`Storage.complete_generation`'s stats, GA state and best, in that order)."""

    generation: int
    state: GAState
    completion: tuple[GenerationStats, dict[str, Any], BestSoFar | None]
    best_so_far: float | None
    fitness: np.ndarray

    @property
    def best_fitness(self) -> float | None:
        """The experiment's best fitness once this generation is stored."""
        best = self.completion[2]
        return best.fitness if best is not None else self.best_so_far


class Coordinator:
    """Advances experiments; `step()` does one bounded round of work and returns quickly."""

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
        self._active: dict[str, _Active] = {}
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
            self._verifier = Verifier(storage, SpotChecks(self.config.verify_rate))
            warm_up()

    # -- the loop --------------------------------------------------------------------------

    def step(self, only: str | None = None) -> bool:
        """One round over the experiments that need work; True while any remains active.

        An experiment is looked at in storage when its results so far complete the
        generation, or every `check_interval_s` (for deadlines, pause and cancel); the lease
        is extended at a third of its time to live. Between those the round only stores
        results as they arrive.
        """
        if self._predecessors:
            self._take_over()
        now = time.monotonic()
        if only is not None:
            candidates = [only]
        else:
            if now >= self._next_scan:
                self._waiting = [e.id for e in self.storage.experiments_needing_work(self.owner)]
                self._next_scan = now + self.config.check_interval_s
            candidates = list(dict.fromkeys([*self._active, *self._waiting]))
        busy = False
        for experiment_id in candidates:
            active = self._active.get(experiment_id)
            if active is not None and now < active.next_check and not active.looks_complete():
                busy = True
                continue
            busy |= self._look_at(experiment_id, now)
        self._collect(self.config.poll_interval_s if busy else 0.0)
        return busy

    def _look_at(self, experiment_id: str, now: float) -> bool:
        try:
            experiment = self.storage.get_experiment(experiment_id)
        except NotFound:
            self._active.pop(experiment_id, None)
            return False
        if experiment.status not in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING):
            self._drop(experiment.id)
            return False
        active = self._active.get(experiment_id)
        renew = active is None or now >= active.lease_renew_at
        if renew and not self.storage.acquire_lease(
            experiment.id, self.owner, self.config.lease_ttl_s
        ):
            self._active.pop(experiment.id, None)
            return False
        try:
            busy = self._advance(experiment)
        except InvalidTransition:  # paused or cancelled by a user while we worked on it
            self._drop(experiment.id)
            return False
        active = self._active.get(experiment_id)
        if active is not None:
            if active.lease_renew_at <= now:
                active.lease_renew_at = now + self.config.lease_ttl_s / 3
            active.next_check = now + self.config.check_interval_s
        return busy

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

    def run_until_done(
        self, experiment_id: str, max_seconds: float | None = None
    ) -> ExperimentRecord:
        """Drive one experiment until it completes, fails, is cancelled or is paused."""
        started = time.monotonic()
        while self.step(only=experiment_id):
            if max_seconds is not None and time.monotonic() - started > max_seconds:
                break
        return self.storage.get_experiment(experiment_id)

    def release_all(self) -> None:
        """Give up every experiment (their leases are released) and finish storage upkeep."""
        for experiment_id in list(self._active):
            self._drop(experiment_id)
        self._upkeep.shutdown(wait=True)
        self._upkeep = ThreadPoolExecutor(max_workers=1, thread_name_prefix="umevo-upkeep")

    # -- one experiment --------------------------------------------------------------------

    def _advance(self, experiment: ExperimentRecord) -> bool:
        active = self._active.get(experiment.id)
        if active is None or active.state.generation != experiment.current_generation:
            active = self._load(experiment)  # first sight, or another coordinator moved it on
        if active is None:
            return False
        if experiment.status == ExperimentStatus.QUEUED:
            self.storage.set_status(experiment.id, ExperimentStatus.RUNNING)
        # Finishing a generation flows straight into starting the next: no idle poll between.
        best = active.best_so_far = experiment.best_fitness
        just_completed = False
        while not active.state.stopped:
            g = active.state.generation
            if active.looks_complete():
                # Every result of g is stored, as far as this coordinator counted: complete
                # it without reading it first (storage checks for itself), and start and
                # dispatch g + 1 in the same transaction.
                try:
                    dispatched, best = self._complete_and_start(experiment.id, active, g, best)
                except IncompleteGeneration:
                    active.counted_generation = -1  # miscounted: read the generation instead
                else:
                    if dispatched:
                        return True
                    just_completed = False  # g + 1 existed (or none follows): read it
                    continue
            generation = self._ensure_generation(experiment.id, active, g, just_completed)
            active.count(g, generation.evaluations, generation.size)
            if generation.evaluations < generation.size:
                return self._dispatch(experiment.id, active, generation)
            best = self._complete_generation(experiment.id, active, g, best)
            just_completed = True
        self._finish(experiment.id, ExperimentStatus.COMPLETED)
        return False

    def _load(self, experiment: ExperimentRecord) -> _Active | None:
        try:
            spec = ExperimentSpec.model_validate(experiment.spec)
        except ValidationError as error:
            self._finish(experiment.id, ExperimentStatus.FAILED, f"stored spec is invalid: {error}")
            return None
        n_genes = genome_layout(spec.organiser).n_genes
        if experiment.ga_state is None:
            state = initial_state(spec.ga, n_genes, spec.seed)
        else:
            state = self._stored_state(experiment.id, experiment.ga_state)
        active = _Active(spec=spec, state=state, spec_json=spec.model_dump(mode="json"))
        self._active[experiment.id] = active
        return active

    def _stored_state(self, experiment_id: str, data: dict[str, Any]) -> GAState:
        """The GA state as stored, its parents filled in from the last complete generation."""
        state = GAState.from_dict(data)
        if state.parents is None and state.generation > 0:
            previous = state.generation - 1
            state = dataclasses.replace(
                state,
                parents=self.storage.get_chromosomes(experiment_id, previous),
                parent_fitness=self.storage.get_fitness(experiment_id, previous),
            )
        return state

    def _ensure_generation(
        self, experiment_id: str, active: _Active, g: int, is_new: bool = False
    ) -> GenerationRecord:
        """The stored generation g, started from the GA's `ask` if it does not exist yet.

        ``is_new``: the previous generation was completed just now, so g is not expected to
        exist; `start_generation` still returns the stored one if it does.
        """
        if not is_new:
            try:
                return self.storage.get_generation(experiment_id, g)
            except NotFound:
                pass
        population = ask_spec(active.spec, active.state)
        active.generation_started = time.perf_counter()
        return self.storage.start_generation(
            experiment_id,
            g,
            generation_seed(active.spec.seed, g),
            population,
            self._batch_size(len(population)),
        )

    def _chromosomes(self, experiment_id: str, active: _Active, g: int) -> np.ndarray:
        """Generation g's stored chromosomes, read once per generation (they never change)."""
        if active.chromosomes is None or active.chromosomes_generation != g:
            active.chromosomes = self.storage.get_chromosomes(experiment_id, g)
            active.chromosomes_generation = g
        return active.chromosomes

    def _batch_size(self, population: int) -> int:
        """The configured size, or an even split over the workers there are now (fewer, larger
        jobs cost less overhead; the results are the same for every split)."""
        if self.config.batch_size is not None:
            return self.config.batch_size
        return max(1, math.ceil(population / self.executor.parallelism()))

    def _dispatch(self, experiment_id: str, active: _Active, generation: GenerationRecord) -> bool:
        """Send out pending and overdue batches; False if the experiment had to be failed."""
        g = generation.generation
        now = datetime.now(UTC)
        tasks = [
            task
            for task in self.storage.pending_or_expired_tasks(experiment_id, g, now)
            if not self._still_queued(task, active.spec, now)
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
            jobs = [self._job_for(t, active.spec_json, generation.seed, chromosomes) for t in tasks]
            self._send(jobs, active)
        self._recover_lost(experiment_id, active, g)
        return True

    def _recover_lost(self, experiment_id: str, active: _Active, g: int) -> None:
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
            and not _answered(active, job)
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

    def _send(self, jobs: Sequence[EvaluationJob], active: _Active) -> None:
        """Submit the jobs, then record in storage, in one transaction, that each task waits
        on its job until a deadline. A crash in between costs at most a duplicate run: the
        task stays due and goes out again, and a result is stored whichever job brings it."""
        dispatches = []
        for job in jobs:
            self._jobs[job.job_id()] = job
            self.executor.submit(job)
            self._event("submitted", job)
            dispatches.append(self._dispatch_of(job, active.spec))
        self.storage.mark_jobs_dispatched(dispatches)

    def _dispatch_of(self, job: EvaluationJob, spec: ExperimentSpec) -> Dispatch:
        """The job's task, its id and its deadline: the job's expected run time from now."""
        deadline = datetime.now(UTC) + timedelta(seconds=self._timeout_s(spec, job.n_chromosomes))
        log.debug("dispatching %s until %s", job.job_id(), deadline.isoformat())
        return Dispatch(
            TaskKey(job.experiment_id, job.generation, job.batch), job.job_id(), deadline
        )

    def _still_queued(self, task: TaskRecord, spec: ExperimentSpec, now: datetime) -> bool:
        """An overdue batch whose job has not even started waits in a backlog, not lost:
        give it a new deadline instead of sending a duplicate (and spending an attempt)."""
        if task.job_id is None or task.state != TaskState.DISPATCHED:
            return False
        if not self.executor.is_waiting(task.job_id):
            return False
        timeout_s = self._timeout_s(spec, task.stop_index - task.first_index)
        return self.storage.extend_deadline(
            task.key, task.job_id, now + timedelta(seconds=timeout_s)
        )

    def _job_for(
        self, task: TaskRecord, spec_json: dict[str, Any], seed: int, chromosomes: np.ndarray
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
        )

    def _timeout_s(self, spec: ExperimentSpec, chromosomes: int) -> float:
        robot_steps = chromosomes * spec.evaluation.copies * spec.evaluation.steps
        expected = robot_steps / self.config.assumed_robot_steps_per_s
        return max(self.config.task_timeout_s, 3.0 * expected)

    def _complete_generation(
        self, experiment_id: str, active: _Active, g: int, best_so_far: float | None
    ) -> float | None:
        """Tell the GA generation g's fitness and store its completion; the best fitness of
        the experiment afterwards."""
        told = self._tell(experiment_id, active, g, best_so_far)
        self.storage.complete_generation(experiment_id, g, *told.completion)
        self._completed(experiment_id, active, told)
        return told.best_fitness

    def _complete_and_start(
        self, experiment_id: str, active: _Active, g: int, best_so_far: float | None
    ) -> tuple[bool, float | None]:
        """Complete generation g and, unless the run stops there, start generation g + 1 with
        its jobs marked dispatched, in one storage transaction; then submit the jobs.

        Returns whether g + 1 was started and dispatched here (not if the run stopped, or if
        g + 1 already existed in storage: it is dispatched from there), and the best fitness
        of the experiment afterwards.

        The jobs are recorded as dispatched before they are submitted: a crash in between
        leaves tasks waiting on jobs that do not exist, which their deadline recovers.
        """
        told = self._tell(experiment_id, active, g, best_so_far)
        if told.state.stopped:
            self.storage.complete_generation(experiment_id, g, *told.completion)
            self._completed(experiment_id, active, told)
            return False, told.best_fitness
        population = ask_spec(active.spec, told.state)
        batch_size = self._batch_size(len(population))
        seed = generation_seed(active.spec.seed, g + 1)
        jobs = [
            EvaluationJob.build(
                experiment_id=experiment_id,
                generation=g + 1,
                batch=batch,
                first_index=first,
                attempt=1,
                spec=active.spec_json,
                generation_seed=seed,
                chromosomes=population[first:stop],
            )
            for batch, (first, stop) in enumerate(batch_bounds(len(population), batch_size))
        ]
        dispatches = tuple(self._dispatch_of(job, active.spec) for job in jobs)
        started = self.storage.complete_and_start_generation(
            experiment_id,
            g,
            *told.completion,
            NextGeneration(seed, population, batch_size, dispatches),
        )
        self._completed(experiment_id, active, told)
        if started is None:
            return False, told.best_fitness
        population.flags.writeable = False
        active.chromosomes, active.chromosomes_generation = population, g + 1
        active.count(g + 1, 0, started.size)
        for job in jobs:
            self._jobs[job.job_id()] = job
            self.executor.submit(job)
            self._event("submitted", job)
        if len(jobs) == 1:  # no result will leave the generation waiting: tidy now
            self._tidy(active, g + 1)
        return True, told.best_fitness

    def _tell(
        self, experiment_id: str, active: _Active, g: int, best_so_far: float | None
    ) -> _Told:
        """The GA told generation g's fitness (as this coordinator stored it, or as read from
        storage), and what its completion stores."""
        population = self._chromosomes(experiment_id, active, g)
        fitness = active.stored_fitness() if active.counted_generation == g else None
        if fitness is None:
            fitness = self.storage.get_fitness(experiment_id, g)
        state = tell(active.spec.ga, active.state, population, fitness)
        best_index = int(np.argmax(fitness))
        best = None
        if best_so_far is None or fitness[best_index] > best_so_far:
            best = BestSoFar(float(fitness[best_index]), g, best_index)
        wall_s = time.perf_counter() - active.generation_started
        # The parents are this generation's stored individuals: keep the state small.
        stored_state = dataclasses.replace(state, parents=None, parent_fitness=None).to_dict()
        stats = GenerationStats.from_fitness(fitness, wall_s)
        return _Told(g, state, (stats, stored_state, best), best_so_far, fitness)

    def _completed(self, experiment_id: str, active: _Active, told: _Told) -> None:
        """Generation ``told.generation`` is stored complete: move on in memory."""
        active.state = told.state
        active.best_so_far = told.best_fitness
        active.generation_started = time.perf_counter()
        # Jobs of finished generations need not stay in memory (each holds its chromosomes);
        # a late result for one is checked against a job rebuilt from storage.
        self._forget_jobs(experiment_id, through_generation=told.generation)
        log.info(
            "%s generation %d: best %.3f mean %.3f",
            experiment_id,
            told.generation,
            told.fitness.max(),
            told.fitness.mean(),
        )
        if told.state.stopped:
            self._finish(experiment_id, ExperimentStatus.COMPLETED)

    # -- results ---------------------------------------------------------------------------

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
            worker = raw.get("worker") if isinstance(raw, dict) else None
            self._reject(job, str(error), worker if isinstance(worker, str) else None)
            return
        if self._verifier is not None:
            refusal = self._verifier.refusal(job, result, lambda: self._record(job))
            if refusal is not None:
                # No attempt is spent on a forgery: the batch's job is sent again as it is
                # (its true answer may still come), so forgeries cannot wear the batch out.
                self._reject(job, refusal, result.worker, spend_attempt=False)
                if refusal.startswith(VERIFICATION_FAILED):  # quarantined just now
                    self._recall(job.experiment_id, result.worker)
                return
        records = [
            EvaluationRecord(
                index=r.index,
                fitness=r.fitness,
                copy_fitness=np.asarray(r.copy_fitness, dtype=np.float64),
                termination={"reason": list(r.termination), "step": list(r.termination_step)},
                behaviour_share=dict(
                    zip(job.spec["organiser"]["behaviours"], r.behaviour_share, strict=True)
                ),
            )
            for r in result.results
        ]
        try:
            stored = self.storage.record_results(
                job.experiment_id, job.generation, records, result.worker
            )
        except NotFound:
            log.warning("result for a generation that does not exist: %s", job.job_id())
            return
        active = self._active.get(job.experiment_id)
        if active is not None and active.counted_generation == job.generation:
            active.evaluated += stored
            every_value = stored == len({r.index for r in records})
            if active.generation_best is not None:
                # Every value stored is verified or below one that is (see `_record`); where
                # another copy's values were kept instead, storage knows the highest.
                best = max(r.fitness for r in records)
                active.generation_best = max(active.generation_best, best) if every_value else None
            if active.fitness is not None:
                if every_value:
                    for r in records:
                        active.fitness[r.index] = r.fitness
                else:  # some values were stored by another copy: storage knows which
                    active.fitness = None
            if active.evaluated < active.size:
                self._tidy(active, job.generation)
        self._event("stored", job)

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
        complete: nothing of it can be stored any more, only spot checks apply).
        """
        active = self._active.get(job.experiment_id)
        if active is not None and active.counted_generation == job.generation:
            if active.generation_best is None:
                active.generation_best = _highest(
                    self.storage.get_fitness(job.experiment_id, job.generation)
                )
            return _best_of(active.best_so_far, active.generation_best)
        try:
            experiment = self.storage.get_experiment(job.experiment_id)
            if experiment.current_generation > job.generation:
                return math.inf
            stored = self.storage.get_fitness(job.experiment_id, job.generation)
        except NotFound:
            return math.inf  # nothing can be stored for it
        return _best_of(experiment.best_fitness, _highest(stored))

    def _tidy(self, active: _Active, generation: int) -> None:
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

    def _event(self, name: str, job: EvaluationJob) -> None:
        if self._on_event is not None:
            self._on_event(name, job)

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
        ids = BatchIds.model_validate({name: raw.get(name) for name in BatchIds.model_fields})
        try:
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
        job = self._job_for(task, spec.model_dump(mode="json"), record.seed, chromosomes)
        return job.model_copy(update={"attempt": ids.attempt})

    def _redispatch_now(self, job: EvaluationJob, new_attempt: bool = True) -> None:
        """A rejected batch goes out again at once, as a new attempt (bounded by max_attempts),
        or as the same job (``new_attempt=False``: nothing spent, and a no-op while the job is
        still queued or running)."""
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

    # -- bookkeeping -----------------------------------------------------------------------

    def _finish(
        self, experiment_id: str, status: ExperimentStatus, error: str | None = None
    ) -> None:
        self.storage.set_status(experiment_id, status, error=error)
        ended = experiment_id in self._active  # (a completed run may be finished twice)
        self._drop(experiment_id)
        if status.is_final and ended:  # its write-ahead log can go now (release_all waits)
            self._upkeep.submit(self._checkpoint, truncate=True)

    def _drop(self, experiment_id: str) -> None:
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


def _answered(active: _Active, job: EvaluationJob) -> bool:
    """Whether this coordinator stored every fitness of the job's batch (as far as it counted)."""
    if active.fitness is None or active.counted_generation != job.generation:
        return False
    return not np.isnan(active.fitness[job.first_index : job.first_index + job.n_chromosomes]).any()


def _highest(fitness: np.ndarray) -> float:
    """The highest fitness stored (NaN: none yet), or -inf when nothing is stored."""
    stored = fitness[~np.isnan(fitness)]
    return float(stored.max()) if stored.size else -math.inf


def _best_of(best_so_far: float | None, generation_best: float) -> float | None:
    """The higher of the two, None when neither holds a stored value."""
    best = generation_best if best_so_far is None else max(best_so_far, generation_best)
    return None if best == -math.inf else best
