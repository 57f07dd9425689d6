"""What a coordinator is configured with and keeps in memory about each experiment it
holds (a cache of storage), and small helpers on it."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from core.search.protocol import Search, SearchState, search_for
from core.spec import ExperimentSpec
from server.coordinator.trust import DEFAULT_PROBATION
from server.coordinator.verify import DEFAULT_RATE
from server.execution.messages import EvaluationJob
from server.storage import Dispatch, ResultBatch


@dataclass(frozen=True)
class CoordinatorConfig:
    # Chromosomes per job; None: the experiment's share of the live workers (`_batch_size`).
    batch_size: int | None = None
    # Experiments this coordinator advances at once; None: every one it can lease. With
    # several coordinators on one database, a cap is what makes them share a study.
    max_experiments: int | None = None
    task_timeout_s: float = 6.0  # the least time a job gets before it is re-dispatched
    lease_ttl_s: float = 15.0
    poll_interval_s: float = 0.05
    max_attempts: int = 5  # dispatches of one batch before the experiment is failed
    check_interval_s: float = 0.25  # look at an experiment this often even without new results
    # Every this many looks, a look reads storage (pause, cancel, another coordinator's moves)
    # even while nothing can have changed that the coordinator knows of: no deadline it holds
    # in memory passed, no lease to renew. The other looks only ask which jobs are lost.
    storage_look_every: int = 4
    assumed_robot_steps_per_s: float = 1.0e6  # per worker, to stretch deadlines of big jobs
    upkeep_interval_s: float = 1.0  # storage checkpoints at most this often
    # A valid result that does not complete its generation is held in memory up to this
    # long, to be written with the generation's boundary (one transaction for the whole
    # generation) or with the others held by then; 0: each is written as it arrives. A
    # coordinator killed meanwhile loses them as it loses a result it popped and had not
    # stored: the batch is sent again at its deadline, and evaluated again to the same values.
    write_behind_s: float = 0.5
    # Re-evaluate claims before they count (for workers that are not this server's own
    # processes): every would-be best so far, and spot checks at this rate (`verify`).
    verify_results: bool = False
    verify_rate: float = DEFAULT_RATE
    # A new worker identity's first batches are re-evaluated whole (`trust.TrustSchedule`).
    verify_probation: int = DEFAULT_PROBATION
    worker_auth: str = "auto"  # "required": unsigned results refused even without identities


@dataclass(frozen=True)
class LastResults:
    """A valid result as the records to store: one that completes its generation, or one
    held to be written with its generation's boundary."""

    job: EvaluationJob
    records: ResultBatch
    worker: str


@dataclass
class Active:
    """What the coordinator keeps in memory about an experiment it holds the lease for.

    Only a cache: everything here can be rebuilt from storage at any time.
    """

    spec: ExperimentSpec
    state: SearchState
    spec_json: dict[str, Any] = field(default_factory=dict)  # spec.model_dump(mode="json")
    generation_started: float = field(default_factory=time.perf_counter)
    next_check: float = 0.0  # monotonic time of the next look even without results
    lease_renew_at: float = 0.0  # monotonic time at which to extend the lease
    next_storage_look: float = 0.0  # monotonic time of the next look that reads storage
    # Monotonic deadlines of the batches this coordinator dispatched or extended in the
    # generation under evaluation: a look reads storage once one of them has passed.
    deadlines: dict[int, float] = field(default_factory=dict)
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
    # Rollbacks of the experiment so far (jobs carry it), and which values of the counted
    # generation an identity delivered unverified (index -> identity id; complete only while
    # ``unverified_known``, else read from storage): the elites among them are re-evaluated
    # before the generation is told to the GA.
    epoch: int = 0
    unverified: dict[int, str] = field(default_factory=dict)
    unverified_known: bool = False
    # (batch, identity id) -> values stored unverified, not yet written as provenance: written
    # before the generation is told to the GA, or before looking for taints.
    pending_provenance: dict[tuple[int, str], int] = field(default_factory=dict)
    taint_version: int = -1  # `Identities.quarantine_version` last looked for taints at
    # Valid results of the counted generation not written yet (`write_behind_s`), counted in
    # ``evaluated`` and ``fitness`` as if stored; since when the oldest of them is held.
    held: list[LastResults] = field(default_factory=list)
    held_since: float = 0.0

    @property
    def search(self) -> Search:
        """The search the spec asks for (the GA or CMA-ES)."""
        return search_for(self.spec)

    def looks_complete(self) -> bool:
        return self.counted_generation == self.state.generation and self.evaluated >= self.size

    def count(self, generation: int, evaluated: int, size: int) -> None:
        """Count the results of a generation from what storage holds of it now (the fitness
        stored so far is kept if it is the generation already counted)."""
        if generation != self.counted_generation:
            self.fitness = np.full(size, np.nan)
            self.deadlines = {}
            self.generation_best = -math.inf if evaluated == 0 else None
            self.unverified = {}
            self.unverified_known = evaluated == 0
            self.pending_provenance = {}
        self.counted_generation, self.evaluated, self.size = generation, evaluated, size

    def hold_deadlines(self, dispatches: Sequence[Dispatch]) -> None:
        """Remember when the dispatched batches of the generation counted fall due."""
        now_wall, now = datetime.now(UTC), time.monotonic()
        for d in dispatches:
            if d.key.generation == self.counted_generation:
                self.deadlines[d.key.batch] = now + (d.deadline - now_wall).total_seconds()

    def needs_storage(self, now: float) -> bool:
        """Whether a look must read storage now: its periodic look is due, the lease is to
        be renewed, a held deadline passed, or the generation is not counted (or complete)."""
        return (
            now >= self.next_storage_look
            or now >= self.lease_renew_at
            or self.counted_generation != self.state.generation
            or self.evaluated >= self.size
            or any(d <= now for d in self.deadlines.values())
        )

    def stored_fitness(self) -> np.ndarray | None:
        """The counted generation's fitness if this coordinator stored every value of it."""
        if self.fitness is None or np.isnan(self.fitness).any():
            return None
        fitness = self.fitness.copy()
        fitness.flags.writeable = False
        return fitness


def answered(active: Active, job: EvaluationJob) -> bool:
    """Whether this coordinator stored every fitness of the job's batch (as far as it counted)."""
    if active.fitness is None or active.counted_generation != job.generation:
        return False
    return not np.isnan(active.fitness[job.first_index : job.first_index + job.n_chromosomes]).any()


def highest(fitness: np.ndarray) -> float:
    """The highest fitness stored (NaN: none yet), or -inf when nothing is stored."""
    stored = fitness[~np.isnan(fitness)]
    return float(stored.max()) if stored.size else -math.inf


def best_of(best_so_far: float | None, generation_best: float) -> float | None:
    """The higher of the two, None when neither holds a stored value."""
    best = generation_best if best_so_far is None else max(best_so_far, generation_best)
    return None if best == -math.inf else best
