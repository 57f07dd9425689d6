"""The generation boundary: the search told a complete generation's fitness, its completion
stored, and the next generation started and dispatched in the same transaction."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.rng import generation_seed
from core.search.protocol import SearchState
from server.coordinator.intake import LastResults, ResultIntake
from server.coordinator.state import (
    Active,
)
from server.execution.messages import EvaluationJob
from server.storage import (
    BestSoFar,
    Conflict,
    ExperimentStatus,
    GenerationStats,
    IncompleteGeneration,
    NextGeneration,
    NotFound,
    batch_bounds,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Told:
    """Generation ``generation`` told to the GA: the new state, and what completing it stores
    (`Storage.complete_generation`'s stats, GA state and best, in that order)."""

    generation: int
    state: SearchState
    completion: tuple[GenerationStats, dict[str, Any], BestSoFar | None]
    best_so_far: float | None
    fitness: np.ndarray

    @property
    def best_fitness(self) -> float | None:
        """The experiment's best fitness once this generation is stored."""
        best = self.completion[2]
        return best.fitness if best is not None else self.best_so_far


class GenerationBoundary(ResultIntake):
    """Completes a generation and starts the next."""

    def _tell(
        self,
        experiment_id: str,
        active: Active,
        g: int,
        best_so_far: float | None,
        fitness: np.ndarray | None = None,
    ) -> Told:
        """The GA told generation g's fitness (``fitness`` if given, else as this coordinator
        stored it, or as read from storage), and what its completion stores."""
        population = self._chromosomes(experiment_id, active, g)
        if fitness is None and active.counted_generation == g:
            fitness = active.stored_fitness()
        if fitness is None:
            self._flush(experiment_id)
            fitness = self.storage.get_fitness(experiment_id, g)
        state = active.search.tell(active.spec, active.state, population, fitness)
        best_index = int(np.argmax(fitness))
        best = None
        if best_so_far is None or fitness[best_index] > best_so_far:
            best = BestSoFar(float(fitness[best_index]), g, best_index)
        wall_s = time.perf_counter() - active.generation_started
        # The GA's parents are this generation's stored individuals: kept out of the state.
        stored_state = active.search.stored(state)
        stats = GenerationStats.from_fitness(fitness, wall_s)
        return Told(g, state, (stats, stored_state, best), best_so_far, fitness)

    def _complete_generation(
        self, experiment_id: str, active: Active, g: int, best_so_far: float | None
    ) -> float | None:
        """Tell the GA generation g's fitness and store its completion; the best fitness of
        the experiment afterwards."""
        told = self._tell(experiment_id, active, g, best_so_far)
        self.storage.complete_generation(experiment_id, g, *told.completion)
        self._completed(experiment_id, active, told)
        return told.best_fitness

    def _complete_and_start(
        self, experiment_id: str, active: Active, g: int, best_so_far: float | None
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
        return self._start_next(experiment_id, active, told), told.best_fitness

    def _complete_with(self, active: Active, last: LastResults, fitness: np.ndarray) -> bool:
        """Store the results that complete their generation (``fitness``: all of its values,
        theirs included) in the boundary's own transaction, which starts and dispatches the
        next generation: one write instead of two, and no look first. False, with nothing
        written, where that cannot be done (the run stops here, the experiment was paused or
        cancelled meanwhile, a result was stored already): the caller stores them as usual."""
        job = last.job
        g = job.generation
        told = self._tell(job.experiment_id, active, g, active.best_so_far, fitness)
        if told.state.stopped:
            return False
        try:
            started = self._start_next(job.experiment_id, active, told, last)
        except (Conflict, IncompleteGeneration, NotFound) as error:
            log.debug("storing the last results of %s on their own: %s", job.job_id(), error)
            return False
        if started:  # the transaction found it running and started g + 1: as good as a look
            now = time.monotonic()
            active.next_check = now + self.config.check_interval_s
            active.next_storage_look = now + (
                self.config.check_interval_s * self.config.storage_look_every
            )
        return True

    def _start_next(
        self, experiment_id: str, active: Active, told: Told, last: LastResults | None = None
    ) -> bool:
        """Complete ``told.generation`` (storing ``last`` first) and start the next with its
        jobs marked dispatched, in one transaction; then submit the jobs. True if the next
        generation was started and dispatched here."""
        g = told.generation
        population = active.search.ask(active.spec, told.state)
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
                epoch=active.epoch,
            )
            for batch, (first, stop) in enumerate(batch_bounds(len(population), batch_size))
        ]
        dispatches = tuple(self._dispatch_of(job, active.spec) for job in jobs)
        started = self.storage.complete_and_start_generation(
            experiment_id,
            g,
            *told.completion,
            NextGeneration(seed, population, batch_size, dispatches),
            last_results=() if last is None else last.records,
            worker=None if last is None else last.worker,
            earlier_results=[(h.records, h.worker) for h in active.held],
        )
        held, active.held = active.held, []  # stored with the boundary
        self._completed(experiment_id, active, told)
        for delivered in held:
            self._event("stored", delivered.job)
        if last is not None:
            self._event("stored", last.job)
        if started is None:
            active.next_check = 0.0  # g + 1 was started elsewhere: look at it now
            return False
        population.flags.writeable = False
        active.chromosomes, active.chromosomes_generation = population, g + 1
        active.count(g + 1, 0, started.size)
        active.hold_deadlines(dispatches)
        self._submit_all(jobs)
        if len(jobs) == 1:  # no result will leave the generation waiting: tidy now
            self._tidy(active, g + 1)
        return True

    def _completed(self, experiment_id: str, active: Active, told: Told) -> None:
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
