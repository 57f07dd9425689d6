"""One coordinator loop: ask -> persist chromosomes -> dispatch batches -> collect and
validate results -> persist fitness -> tell -> persist GA state -> next generation.

Every step reads what it needs from storage and writes idempotently, so the loop can be
killed at any point and resumed by any coordinator (a lease in the database makes sure only
one advances an experiment at a time). A job whose worker's heartbeat lapsed is re-dispatched
at once (`Executor.lost`); any other lost job (Redis lost it, say) when its deadline passes;
late or duplicated results are ignored by the storage.

Storage is the truth, read sparingly: a result is validated and stored (one write) and
counted in memory; the experiment is looked at again when the count says its generation is
complete, when a deadline this coordinator holds passes, when its lease is to be renewed, or
every `check_interval_s` x `storage_look_every` (1 s: pause, cancel, anything another
process changed); the looks every `check_interval_s` between those only ask the executor
which jobs are lost. The boundary between two generations is one write:
completing g and starting g + 1 with its tasks marked dispatched, before its jobs are
submitted. What the coordinator stored itself (chromosomes from `ask`, fitness it stored
every value of) is not read back. Storage upkeep (SQLite checkpoints) runs on a thread of
its own, while workers compute.

With ``verify_results`` (on for RQ workers, whose results anyone who can write to Redis could
forge), a valid result is also checked by re-evaluation before it counts (`verify.Verifier`):
its best individual whenever that reaches the experiment's highest stored fitness, and spot
checks. A disproved batch is rejected whole and its worker quarantined for the experiment.
Results of worker identities (`trust`) are authenticated first; a caught identity's
unverified results send the experiment back to the first generation holding them
(`rollback`).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from pydantic import ValidationError

from core.rng import generation_seed
from core.search.protocol import SearchState, search_for
from core.spec import ExperimentSpec
from server.coordinator.rollback import IdentityCaught, Rollbacks
from server.coordinator.state import (
    Active,
    CoordinatorConfig,
)
from server.events import experiment_event
from server.storage import (
    ExperimentRecord,
    ExperimentStatus,
    GenerationRecord,
    IncompleteGeneration,
    InvalidTransition,
    NotFound,
)

__all__ = ["Coordinator", "CoordinatorConfig"]


class Coordinator(Rollbacks):
    """Advances experiments; `step()` does one bounded round of work and returns quickly."""

    def step(self, only: str | None = None) -> bool:
        """One round over the experiments that need work; True while any remains active.

        An experiment is looked at in storage when its results so far complete the
        generation, or every `check_interval_s` (for lost jobs and deadlines it holds; storage
        itself, for pause and cancel, every `storage_look_every` looks); the lease
        is extended at a third of its time to live. Between those the round only stores
        results as they arrive.
        """
        if self._predecessors:
            self._take_over()
        self._flush_due()
        self._reopen_caught()  # completed runs a caught identity contributed to (`reopen`)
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
            # A boundary puts the next check off (it is as good as a look), so generations
            # shorter than check_interval_s would never be looked at: the lease is renewed
            # when due all the same.
            if (
                active is not None
                and now < active.next_check
                and now < active.lease_renew_at
                and not active.looks_complete()
            ):
                busy = True
                continue
            if active is not None and not active.needs_storage(now):
                # Nothing this coordinator knows of can have changed in storage: only ask
                # which of its jobs are lost (their workers gone).
                self._recover_lost(experiment_id, active, active.state.generation)
                active.next_check = now + self.config.check_interval_s
                busy = True
                continue
            busy |= self._look_at(experiment_id, now)
        self._collect(self._wait_s(candidates, scanning=only is None) if busy else 0.0)
        return busy

    def _wait_s(self, candidates: list[str], *, scanning: bool) -> float:
        """How long this step waits for results: until the next look at one of the
        candidates falls due, or the next scan for new work (a result that arrives ends the
        wait sooner), so that waiting for a generation's results takes a few polls, not one
        every `poll_interval_s`. No look is put off by it: until then a step would only
        collect results. Never less than `poll_interval_s`, nor more than the larger of it
        and `check_interval_s`."""
        poll_s = self.config.poll_interval_s
        due = self._next_scan if scanning else math.inf
        for experiment_id in candidates:
            active = self._active.get(experiment_id)
            if active is None or active.looks_complete():
                return poll_s  # looked at in every step
            due = min(due, active.next_check, active.lease_renew_at)
            if active.held:
                due = min(due, active.held_since + self.config.write_behind_s)
        return max(min(due - time.monotonic(), self.config.check_interval_s), poll_s)

    def _look_at(self, experiment_id: str, now: float) -> bool:
        self._flush(experiment_id)  # storage is read: it holds every result counted
        try:
            experiment = self.storage.get_experiment(experiment_id)
        except NotFound:
            self._active.pop(experiment_id, None)
            return False
        if experiment.status not in (ExperimentStatus.QUEUED, ExperimentStatus.RUNNING):
            self._drop(experiment.id)
            return False
        active = self._active.get(experiment_id)
        if active is None and self._at_capacity():
            return False  # left for another coordinator, or for when one of ours ends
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
            active.next_storage_look = (
                now + self.config.check_interval_s * self.config.storage_look_every
            )
            # Deadlines that passed were looked at just now (sent again, extended or done).
            active.deadlines = {b: d for b, d in active.deadlines.items() if d > now}
        return busy

    def _at_capacity(self) -> bool:
        cap = self.config.max_experiments
        return cap is not None and len(self._active) >= cap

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

    def _advance(self, experiment: ExperimentRecord) -> bool:
        experiment = self._rolled_back(experiment)
        active = self._active.get(experiment.id)
        if active is None or active.state.generation != experiment.current_generation:
            active = self._load(experiment)  # first sight, or another coordinator moved it on
        if active is None:
            return False
        if experiment.status == ExperimentStatus.QUEUED:
            self.storage.set_status(experiment.id, ExperimentStatus.RUNNING)
            experiment_event("started", experiment.id, experiment.current_generation)
        # Finishing a generation flows straight into starting the next: no idle poll between.
        try:
            waiting = self._run_generations(experiment, active)
        except IdentityCaught:  # an elite did not reproduce: roll back at the next look
            active.next_check = active.next_storage_look = 0.0
            return True
        if waiting is not None:
            return waiting
        self._finish(experiment.id, ExperimentStatus.COMPLETED)
        return False

    def _run_generations(self, experiment: ExperimentRecord, active: Active) -> bool | None:
        """Complete, start and dispatch generations until one waits for results (True; False
        if the experiment had to be failed) or the run stops (None)."""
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
        return None

    def _load(self, experiment: ExperimentRecord) -> Active | None:
        try:
            spec = ExperimentSpec.model_validate(experiment.spec)
        except ValidationError as error:
            self._finish(experiment.id, ExperimentStatus.FAILED, f"stored spec is invalid: {error}")
            return None
        if experiment.ga_state is None:
            state = search_for(spec).initial_state(spec)
        else:
            state = self._stored_state(experiment.id, spec, experiment.ga_state)
        active = Active(spec=spec, state=state, spec_json=spec.model_dump(mode="json"))
        if self._verifier is not None:
            active.epoch = self.storage.rollback_epoch(experiment.id)
        self._active[experiment.id] = active
        return active

    def _stored_state(
        self, experiment_id: str, spec: ExperimentSpec, data: dict[str, Any]
    ) -> SearchState:
        """The search's state as stored (the GA's parents filled in from the last complete
        generation)."""

        def read(generation: int) -> tuple[Any, Any]:
            return (
                self.storage.get_chromosomes(experiment_id, generation),
                self.storage.get_fitness(experiment_id, generation),
            )

        state: SearchState = search_for(spec).restored(data, read)
        return state

    def _ensure_generation(
        self, experiment_id: str, active: Active, g: int, is_new: bool = False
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
        population = active.search.ask(active.spec, active.state)
        active.generation_started = time.perf_counter()
        return self.storage.start_generation(
            experiment_id,
            g,
            generation_seed(active.spec.seed, g),
            population,
            self._batch_size(len(population)),
        )
