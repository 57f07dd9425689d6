"""A discrete-event model (simpy) of umevo's dispatch loop on many machines: coordinators,
one Redis, one database and W workers, running E experiments at once.

What each process does mirrors the service (server/coordinator/coordinator.py,
server/execution/rq_executor.py, worker/):

- A coordinator is one thread that serves, in arrival order, every result of its
  experiments and every check of them. A result costs `result_s` (validate, record_results,
  count). When a generation's last result is stored the coordinator tells the GA, asks for
  the next population and stores both in one boundary transaction (`boundary_s`), then
  submits the jobs one by one (`submit_s`, of which Redis serves `submit_redis_s`); a job
  can start as soon as it is submitted. A generation of more than one job has its
  moving-obstacle trajectory computed once, on the coordinator, as its first job is
  submitted (`trajectory_s`: `TrajectoryPublisher.key_for`); its write to Redis, and each
  worker's read of it, are not measured and not counted.
- Checks (`Active.next_check`, `needs_storage`): each experiment whose generation is out is
  checked `check_interval_s` after its boundary and after each check; a check reads storage
  (get_experiment, get_generation, pending_or_expired_tasks: `look_s`) once
  `check_interval_s` x `storage_look_every` has passed since the boundary or the last such
  look; the checks between only ask the executor which jobs are lost (`check_s`, not
  measured: 0 unless given). A generation shorter than `check_interval_s` is not checked
  (but for the lease's renewal every 5 s, left out below).
- Batches: UMEVO_BATCH_SIZE, or population / live workers (the coordinator counts all the
  workers, whatever number of experiments share them).
- Redis is one single-threaded server: each job's Redis work (submission, the worker's
  dequeue and bookkeeping, the result's push and pop) queues for it.
- The database: SQLite has one writer, so the write share of every coordinator's work holds
  one lock shared by all coordinators; on Postgres the writes of different coordinators run
  concurrently (the measured per-call latency is inside the coordinator's own times).
- A worker takes jobs from one FIFO queue: Redis work (one visit per job, for all of RQ's
  commands), its own per-job overhead (RQ bookkeeping, decoding, the waits of its Redis
  round trips), the trajectory only for a generation of one job (carried otherwise) and
  unless it has it (a cache of 8 per process; after such a job a worker that finds the
  queue empty computes the next generation's ahead, `prepare_next_generation`, and a job
  that arrives meanwhile waits for it), then evaluates its batch. An individual's
  evaluation time is drawn from a gamma distribution with the measured mean and spread
  (robots die young in a young population), so equal-sized batches take unequal times and a
  generation waits for its slowest batch.

Left out: network latency beyond Redis's round trips, worker machines of unequal speed,
Redis's memory and bandwidth, the database server's own CPU limit (Postgres), lease
renewals (a look and a lease write every 5 s, due even between checks) and the
coordinator's scan for new experiments, a check's lateness when the coordinator's wait for
results began just before it fell due (up to `poll_interval_s`), garbage collections,
failures and re-dispatch.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Generator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import simpy

# A worker's trajectory cache holds what core.evaluation.evaluate._trajectory's does.
from core.evaluation.evaluate import TRAJECTORIES_KEPT


@dataclass(frozen=True)
class Costs:
    """What one step of the loop costs, in seconds (from benchmarks/scaling_costs.json)."""

    evaluation_s: float  # one generation evaluated in one process (population individuals)
    individual_cv: float  # spread of the individuals' evaluation times
    population: int = 100
    worker_s: float = 0.006  # a worker's own time per job beyond evaluating (CPU + waits)
    worker_s_per_chromosome: float = 0.0  # decoding grows with the batch
    trajectory_s: float = 0.002  # a generation's moving obstacles, computed once
    worker_redis_s: float = 0.0008  # Redis's time per job on the worker's side
    submit_s: float = 0.0006  # coordinator's time to submit a job (RQ enqueue)
    submit_s_per_chromosome: float = 0.0
    submit_redis_s: float = 0.0002  # Redis's time per submitted job
    submit_redis_s_per_chromosome: float = 0.0
    boundary_s: float = 0.008  # tell, ask, the boundary transaction, building the jobs
    result_s: float = 0.004  # validating and storing one result
    # Verifying a result (`server.coordinator.verify`: re-evaluating its would-be best so far
    # and its spot check) on the coordinator, as a share of the job's evaluation time
    # (`coordinator_cost.py --verify`: `re_evaluation_share_of_evaluation`); outside the
    # write transaction.
    verify_share: float = 0.0
    look_s: float = 0.003  # a check that reads storage (three reads)
    check_s: float = 0.0  # a check that asks only which jobs are lost (not measured)
    check_interval_s: float = 0.25
    storage_look_every: int = 4  # checks per look that reads storage (CoordinatorConfig's)
    write_share: float = 0.5  # of coordinator work, the part inside a write transaction
    single_writer: bool = True  # SQLite: one writer across all coordinators
    # Postgres as a resource that saturates: its server's time per write transaction at
    # saturation (1 / the transactions per second it commits) and per byte written (1 / its
    # bytes per second), `emulated_database.capacity`; each result and each boundary is one
    # write transaction of these sizes. 0: the server never saturates.
    db_transaction_s: float = 0.0
    db_byte_s: float = 0.0
    result_bytes_per_chromosome: float = 0.0  # a result's transaction, per chromosome
    boundary_bytes: float = 0.0  # bytes a boundary's transaction writes

    def scaled(self, **changes: Any) -> Costs:
        return replace(self, **changes)


@dataclass(frozen=True)
class Scenario:
    workers: int
    experiments: int = 1
    coordinators: int = 1
    batch_size: int | None = None  # None: ceil(population / workers), as the service does
    # Proposed instead of the service's split: batches sized to the experiment's share of the
    # workers, ceil(population x experiments / workers) (not what the coordinator does now).
    share_workers: bool = False
    generations: int = 8  # per experiment; the first is not measured (warm-up)
    seed: int = 0
    warm_up: int = 1  # generations per experiment before the measured window (at least 1)
    # Each (experiment, generation)'s individuals' evaluation times, in population order, to
    # replay a measured workload (`emulated_scale.py`) instead of drawing them; None: drawn.
    workload: Mapping[tuple[int, int], np.ndarray] | None = field(default=None, compare=False)

    def batch(self, population: int) -> int:
        if self.batch_size is not None:
            return min(self.batch_size, population)
        share = self.experiments if self.share_workers else 1
        return min(population, max(1, math.ceil(population * share / self.workers)))


@dataclass
class Outcome:
    """Figures over the measured window (from every experiment's first generation's end to
    the moment the first experiment finishes its last)."""

    efficiency: float  # serial evaluation / (workers x wall): evaluating share of the workers
    cpu_efficiency: float  # serial evaluation / all the service's busy time (idle excluded)
    generations_per_s: float
    window_s: float
    # Busy shares: the busiest coordinator, Redis, the database (SQLite's write lock; on
    # Postgres its server's write capacity, 0 where not given), the workers.
    utilisation: dict[str, float]
    jobs_per_generation: int
    bottleneck: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "efficiency": self.efficiency,
            "cpu_efficiency": self.cpu_efficiency,
            "generations_per_s": self.generations_per_s,
            "window_s": self.window_s,
            "utilisation": self.utilisation,
            "jobs_per_generation": self.jobs_per_generation,
            "bottleneck": self.bottleneck,
        }


@dataclass
class _Job:
    experiment: int
    generation: int
    chromosomes: int
    evaluation_s: float
    carried: bool  # its trajectory computed by the coordinator (a generation of > 1 job)


@dataclass
class _Experiment:
    index: int
    coordinator: int
    generation: int = 0
    outstanding: int = 0
    done: bool = False
    next_storage_look: float = 0.0  # when a check next reads storage
    ends: list[float] = field(default_factory=list)  # each generation's end
    serial: list[float] = field(default_factory=list)  # each generation's serial time


class _Busy:
    """Time-weighted busy clocks, counted only inside the measuring window afterwards."""

    def __init__(self) -> None:
        self.intervals: dict[str, list[tuple[float, float]]] = {}

    def add(self, name: str, start: float, end: float) -> None:
        if end > start:
            self.intervals.setdefault(name, []).append((start, end))

    def within(self, name: str, a: float, b: float) -> float:
        return sum(max(0.0, min(e, b) - max(s, a)) for s, e in self.intervals.get(name, []))


class Model:
    def __init__(self, costs: Costs, scenario: Scenario) -> None:
        self.c, self.s = costs, scenario
        self.env = simpy.Environment()
        self.rng = np.random.default_rng(scenario.seed)
        self.queue: simpy.Store = simpy.Store(self.env)
        self.redis = simpy.Resource(self.env, 1)
        self.db = simpy.Resource(self.env, 1)
        self.inboxes = [simpy.Store(self.env) for _ in range(scenario.coordinators)]
        self.experiments = [
            _Experiment(i, i % scenario.coordinators) for i in range(scenario.experiments)
        ]
        self.busy = _Busy()
        self.all_done = self.env.event()
        self.finished = 0

    # -- building blocks --------------------------------------------------------------------

    def _hold(self, name: str, seconds: float) -> Generator[Any, Any, None]:
        start = self.env.now
        yield self.env.timeout(seconds)
        self.busy.add(name, start, self.env.now)

    def _coordinator_work(
        self, k: int, seconds: float, written: float | None = None
    ) -> Generator[Any, Any, None]:
        """Coordinator k busy; its write share holds the single writer's lock (SQLite). On
        Postgres a write transaction of ``written`` bytes (None: a read) also queues for the
        database server's capacity, and the coordinator waits for whichever ends later:
        its own measured time (the commit's latency inside it) or the server's turn."""
        if not self.c.single_writer:  # Postgres: concurrent writers, one server's capacity
            commit = None
            if written is not None and (self.c.db_transaction_s or self.c.db_byte_s):
                commit = self.env.process(self._database(written))
            yield from self._hold(f"coordinator {k}", seconds)
            if commit is not None and not commit.triggered:
                waited = self.env.now
                yield commit
                self.busy.add(f"coordinator {k}", waited, self.env.now)  # blocked, not free
            return
        if self.s.coordinators == 1:  # it never waits for its own lock; its use is counted
            start = self.env.now
            yield from self._hold(f"coordinator {k}", seconds)
            self.busy.add("database", start, start + seconds * self.c.write_share)
            return
        yield from self._hold(f"coordinator {k}", seconds * (1 - self.c.write_share))
        waited = self.env.now
        with self.db.request() as lock:
            yield lock
            self.busy.add(f"coordinator {k}", waited, self.env.now)  # blocked, not free
            start = self.env.now
            yield self.env.timeout(seconds * self.c.write_share)
            self.busy.add(f"coordinator {k}", start, self.env.now)
            self.busy.add("database", start, self.env.now)

    def _database(self, written: float) -> Generator[Any, Any, None]:
        with self.db.request() as turn:
            yield turn
            seconds = self.c.db_transaction_s + written * self.c.db_byte_s
            yield from self._hold("database", seconds)

    def _redis(self, seconds: float) -> Generator[Any, Any, None]:
        with self.redis.request() as turn:
            yield turn
            yield from self._hold("redis", seconds)

    # -- processes --------------------------------------------------------------------------

    def _boundary(self, k: int, e: _Experiment) -> Generator[Any, Any, None]:
        """Tell, ask, one boundary transaction, then submit the generation's jobs; its
        checks start over from here (`GenerationBoundary._complete_with`)."""
        yield from self._coordinator_work(k, self.c.boundary_s, self.c.boundary_bytes)
        pop = self.c.population
        mean = self.c.evaluation_s / pop
        cv = self.c.individual_cv
        if self.s.workload is not None:
            times = np.asarray(self.s.workload[(e.index, e.generation)], dtype=np.float64)
        elif cv > 0:
            times = self.rng.gamma(1 / cv**2, mean * cv**2, pop)
        else:
            times = np.full(pop, mean)
        e.serial.append(float(times.sum()))
        size = self.s.batch(pop)
        bounds = [(a, min(a + size, pop)) for a in range(0, pop, size)]
        e.outstanding = len(bounds)
        carried = len(bounds) > 1  # RQExecutor._enqueue: jobs_per_generation() > 1
        for i, (a, b) in enumerate(bounds):
            n = b - a
            redis_s = self.c.submit_redis_s + n * self.c.submit_redis_s_per_chromosome
            own = self.c.submit_s + n * self.c.submit_s_per_chromosome - redis_s
            if carried and i == 0:  # the trajectory, computed as the first job is enqueued
                own += self.c.trajectory_s
            start = self.env.now
            yield self.env.timeout(max(0.0, own))
            yield from self._redis(redis_s)
            self.busy.add(f"coordinator {k}", start, self.env.now)
            self.queue.put(_Job(e.index, e.generation, n, float(times[a:b].sum()), carried))
        e.next_storage_look = self.env.now + self.c.check_interval_s * self.c.storage_look_every
        self.env.process(self._check_later(e, e.generation))

    def _check_later(self, e: _Experiment, generation: int) -> Generator[Any, Any, None]:
        """The experiment's next check falls due (`Active.next_check`)."""
        yield self.env.timeout(self.c.check_interval_s)
        self.inboxes[e.coordinator].put(("check", e, generation, 0.0))

    def _check(self, k: int, e: _Experiment) -> Generator[Any, Any, None]:
        """One check (`Coordinator.step`): a look that reads storage once its time has come
        (`Active.needs_storage`), else only the executor's lost jobs."""
        now = self.env.now
        self.env.process(self._check_later(e, e.generation))  # next_check = now + interval
        if now >= e.next_storage_look - 1e-9:  # (the timeouts' sums round)
            e.next_storage_look = now + self.c.check_interval_s * self.c.storage_look_every
            yield from self._coordinator_work(k, self.c.look_s)
        else:
            yield from self._hold(f"coordinator {k}", self.c.check_s)

    def coordinator(self, k: int) -> Generator[Any, Any, None]:
        for e in self.experiments:
            if e.coordinator == k:
                yield from self._boundary(k, e)
        inbox = self.inboxes[k]
        while True:
            kind, e, generation, evaluated_s = yield inbox.get()
            if e.done:
                continue
            if kind == "check":
                if generation == e.generation:  # else a boundary since: its checks follow it
                    yield from self._check(k, e)
                continue
            if self.c.verify_share:
                yield from self._hold(f"coordinator {k}", self.c.verify_share * evaluated_s)
            written = self.c.result_bytes_per_chromosome * self._batch_of(e)
            yield from self._coordinator_work(k, self.c.result_s, written)
            e.outstanding -= 1
            if e.outstanding:
                continue
            e.ends.append(self.env.now)
            e.generation += 1
            if e.generation >= self.s.generations:
                e.done = True
                self.finished += 1
                if self.finished == 1:
                    self.all_done.succeed()
                continue
            yield from self._boundary(k, e)

    def _batch_of(self, e: _Experiment) -> int:
        return self.s.batch(self.c.population)

    def worker(self, w: int) -> Generator[Any, Any, None]:
        name = f"worker {w}"
        computed: OrderedDict[tuple[int, int], None] = OrderedDict()  # its trajectory cache
        upcoming: tuple[int, int] | None = None  # what prepare_next_generation computes
        while True:
            if upcoming is not None and not self.queue.items:
                # Nothing waits: compute ahead; a job that arrives meanwhile waits for it.
                yield from self._hold(name, self.c.trajectory_s)
                _remember(computed, upcoming)
            job: _Job = yield self.queue.get()
            yield from self._redis(self.c.worker_redis_s)  # dequeue, bookkeeping, the push
            self.busy.add(name, self.env.now - self.c.worker_redis_s, self.env.now)
            own = self.c.worker_s + job.chromosomes * self.c.worker_s_per_chromosome
            key = (job.experiment, job.generation)
            if not job.carried:
                if key not in computed:
                    own += self.c.trajectory_s
                _remember(computed, key)
            start = self.env.now
            yield self.env.timeout(own + job.evaluation_s)
            self.busy.add(name, start, start + own)
            self.busy.add(f"evaluating {w}", start + own, self.env.now)
            # A carried trajectory's next generation comes carried too: nothing to prepare.
            upcoming = None if job.carried else (job.experiment, job.generation + 1)
            e = self.experiments[job.experiment]
            self.inboxes[e.coordinator].put(("result", e, job.generation, job.evaluation_s))

    # -- running ----------------------------------------------------------------------------

    def run(self) -> Outcome:
        for k in range(self.s.coordinators):
            self.env.process(self.coordinator(k))
        for w in range(self.s.workers):
            self.env.process(self.worker(w))
        self.env.run(until=self.all_done)
        start = max(e.ends[self.s.warm_up - 1] for e in self.experiments)
        end = self.env.now
        window = end - start
        generations = sum(1 for e in self.experiments for t in e.ends if t > start)
        W = self.s.workers
        evaluating = sum(self.busy.within(f"evaluating {w}", start, end) for w in range(W))
        worker_own = sum(self.busy.within(f"worker {w}", start, end) for w in range(W))
        coordinators = [
            self.busy.within(f"coordinator {k}", start, end) for k in range(self.s.coordinators)
        ]
        redis = self.busy.within("redis", start, end)
        utilisation = {
            "coordinator": max(coordinators) / window,
            "redis": redis / window,
            "database": self.busy.within("database", start, end) / window,
            "workers": (evaluating + worker_own) / (W * window),
        }
        total_busy = evaluating + worker_own + sum(coordinators) + redis
        # The evaluation done inside the window is the serial work it holds (an individual
        # takes as long on a worker as in one process): no edge effects from generations
        # that straddle the window's ends.
        return Outcome(
            efficiency=evaluating / (W * window),
            cpu_efficiency=evaluating / total_busy if total_busy else 0.0,
            generations_per_s=generations / window,
            window_s=window,
            utilisation=utilisation,
            jobs_per_generation=math.ceil(self.c.population / self.s.batch(self.c.population)),
            bottleneck=_bottleneck(
                utilisation,
                (self.c.single_writer and self.s.coordinators > 1)
                or (not self.c.single_writer and self.c.db_transaction_s > 0),
            ),
        )


def _remember(cache: OrderedDict[tuple[int, int], None], key: tuple[int, int]) -> None:
    """Use ``key`` in a least-recently-used cache of TRAJECTORIES_KEPT entries."""
    cache[key] = None
    cache.move_to_end(key)
    while len(cache) > TRAJECTORIES_KEPT:
        cache.popitem(last=False)


def _bottleneck(utilisation: dict[str, float], contended_lock: bool) -> str:
    """What limits throughput: a server busier than 85 % of the time (the database's write
    lock first, when several coordinators contend for it: they wait on it), else the workers
    (compute-bound when they are busy; else they wait at the generation barrier: for the
    coordinator's work between generations and for the generation's slowest batch)."""
    servers = (["database"] if contended_lock else []) + ["coordinator", "redis"]
    for name in servers:
        if utilisation[name] >= 0.85:
            return name
    return "workers (compute)" if utilisation["workers"] >= 0.85 else "generation barrier"


def simulate(costs: Costs, scenario: Scenario) -> Outcome:
    if not 1 <= scenario.warm_up < scenario.generations:
        raise ValueError(
            f"warm_up={scenario.warm_up} must be at least 1 and fewer than the generations "
            f"({scenario.generations}): the window starts after it"
        )
    return Model(costs, scenario).run()
