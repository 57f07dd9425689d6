"""Submit a study's runs to a umevo server, wait for them, and read back what was stored.

Everything goes through the REST API (`server.client.Client`): the same calls a user
makes, whether the server is remote (`--server URL`) or embedded in this process. Each run is
submitted with an Idempotency-Key derived from its key and spec, so running the study again
(after a crash, or on Monday) picks up the same experiments instead of starting new ones.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from core.study.plan import StudyRun
from core.study.selection import Candidate, distinct, ranked_rows
from server.client import FINAL_STATUSES, Client, QuotaExceeded

if TYPE_CHECKING:
    from server.study.run_cache import RunCache

POLL_INTERVAL_S = 1.0
# The longest pause between looks while every run is far from its end: each look costs an API
# call per unfinished run, taken from the CPU the runs compute on (about a tenth of it at 1 s
# in a full study with eight runs at once).
MAX_POLL_INTERVAL_S = 10.0
INDIVIDUALS_PAGE = 200  # the API's largest page of individuals without chromosomes


class StudyError(Exception):
    """The study cannot finish: a run failed or was cancelled, or the server refused a run."""


@dataclass(frozen=True)
class RunResult:
    """What the server stored for one run of the study."""

    run: StudyRun
    experiment_id: str
    best: np.ndarray  # (G,) best fitness per generation
    mean: np.ndarray  # (G,)
    minimum: np.ndarray  # (G,)
    evaluations: int
    best_fitness: float
    best_generation: int
    best_index: int
    best_generation_seed: int
    best_chromosome: np.ndarray
    best_copy_fitness: np.ndarray
    best_termination: tuple[str, ...]
    started_at: str | None  # ISO times the server recorded: provenance, not part of the numbers
    finished_at: str | None
    # Candidates for reporting: the stored best first, then the fittest distinct chromosomes
    # of the last generations (core.study.selection).
    candidates: tuple[Candidate, ...] = ()
    candidate_chromosomes: np.ndarray | None = None  # (M, n_genes)
    # generation -> that generation's fittest chromosome, for the generations asked for.
    generation_bests: dict[int, np.ndarray] | None = None
    generation0: np.ndarray | None = None  # (N, n_genes) generation 0, where asked for


@dataclass(frozen=True)
class FetchPlan:
    """What to read back beyond the history and the best individual."""

    candidates: int = 0  # k: how many candidates for the selection (0: none)
    candidate_generations: int = 5  # taken from this many last generations
    sample_every: int = 0  # fetch every n-th generation's fittest chromosome (0: none)
    generation0: bool = False  # fetch generation 0's chromosomes
    # True: each sampled generation g maps to the best-so-far chromosome at g instead (the
    # fittest of the first generation, up to g, whose best is the highest so far), which is
    # what a search has found by then whatever it keeps in its population (CMA-ES keeps none).
    best_so_far: bool = False

    def samples(self, generations: int) -> list[int]:
        if self.sample_every <= 0:
            return []
        picked = list(range(0, generations, self.sample_every))
        return picked if picked[-1] == generations - 1 else [*picked, generations - 1]


Progress = Callable[[int, int, int], None]  # (generations done, generations in all, runs done)


@dataclass
class _Pace:
    """When a run was first seen at which generation: its rate since, and so when it ends."""

    since_s: float
    since_generation: int

    def seconds_left(self, now_s: float, generation: int, generations: int) -> float | None:
        if generation <= self.since_generation or now_s <= self.since_s:
            return None  # no progress seen yet: no estimate
        rate = (generation - self.since_generation) / (now_s - self.since_s)
        return (generations - generation) / rate


def poll_pause_s(seconds_left: Sequence[float | None], base_s: float, longest_s: float) -> float:
    """How long to wait before the next look: half the time until the soonest run is expected
    to end, between `base_s` and `longest_s`; `base_s` while any run has no estimate yet.
    A run ends at most about half its remaining time (or `longest_s`) before it is seen."""
    if not seconds_left or any(left is None for left in seconds_left):
        return base_s
    soonest = min(left for left in seconds_left if left is not None)
    return min(max(soonest / 2, base_s), max(longest_s, base_s))


def submit_and_wait(
    client: Client,
    runs: Sequence[StudyRun],
    progress: Progress | None = None,
    on_done: Callable[[str, str], None] | None = None,
    max_running: int | None = None,
    poll_interval_s: float = POLL_INTERVAL_S,
    max_poll_interval_s: float = MAX_POLL_INTERVAL_S,
) -> None:
    """Submit every run (idempotently, in order) and block until each has completed; a failed
    or cancelled run stops the study. `on_done(key, experiment_id)` is called as each run
    completes.

    With `max_running`, at most that many runs are unfinished at once and the next is
    submitted as one completes: runs then finish one after another instead of all together
    at the end, so a study interrupted after hours has completed (and cached) most of what it
    computed. None submits every run at once. Which runs share the machine never changes a
    run's result (each is a pure function of its spec).

    Looks come every `poll_interval_s` near a run's expected end and up to
    `max_poll_interval_s` apart while every run is far from it (`poll_pause_s`).
    """
    if max_running is not None and max_running < 1:
        raise ValueError(f"max_running={max_running} must be at least 1 (or None for all)")
    total = sum(run.spec.ga.generations for run in runs)
    waiting = list(runs)
    ids: dict[str, str] = {}
    pending: list[str] = []
    done_generations = {run.key: 0 for run in runs}
    paces: dict[str, _Pace] = {}
    at_quota = False  # the server refused the last one for the token's quota (429)
    while True:
        while waiting and not at_quota and (max_running is None or len(pending) < max_running):
            run = waiting[0]
            try:
                # The study printed its whole cost before it started: its runs are confirmed.
                created = client.submit(
                    run.spec.model_dump(mode="json"), run.idempotency_key(), confirm=True
                )
            except QuotaExceeded:
                if not pending:
                    raise  # nothing of ours to wait for: the quota is someone else's work
                at_quota = True  # submitted again as one of ours ends
                break
            waiting.pop(0)
            ids[run.key] = created["id"]
            pending.append(run.key)
        finished = False
        seconds_left: list[float | None] = []
        for key in list(pending):
            experiment = client.experiment(ids[key])
            done_generations[key] = generation = experiment["current_generation"]
            status = experiment["status"]
            if status not in FINAL_STATUSES:
                now_s = time.monotonic()
                pace = paces.setdefault(key, _Pace(now_s, generation))
                seconds_left.append(pace.seconds_left(now_s, generation, experiment["generations"]))
                continue
            if status != "completed":
                raise StudyError(
                    f"run {key} (experiment {ids[key]}) ended {status}: "
                    f"{experiment.get('error') or 'no error recorded'}; see "
                    f"'umevo status {ids[key]}'. Fix the cause and run the study again: "
                    "completed runs are reused"
                )
            done_generations[key] = experiment["generations"]
            pending.remove(key)
            finished = True
            at_quota = False
            if on_done is not None:
                on_done(key, ids[key])
        if progress is not None:
            runs_done = len(runs) - len(pending) - len(waiting)
            progress(sum(done_generations.values()), total, runs_done)
        if not pending and not waiting:
            return
        if not (finished and waiting):  # a completed run makes room: submit the next at once
            time.sleep(poll_pause_s(seconds_left, poll_interval_s, max_poll_interval_s))


def _fitness_rows(client: Client, experiment_id: str, generation: int) -> list[Any]:
    rows: list[Any] = []
    while True:
        page = client.individuals(
            experiment_id, generation, INDIVIDUALS_PAGE, len(rows), chromosomes=False
        )
        rows.extend((generation, item["index"], item["fitness"]) for item in page["items"])
        if not page["items"] or len(rows) >= page["total"]:
            return rows


def _chromosome(client: Client, experiment_id: str, generation: int, index: int) -> np.ndarray:
    page = client.individuals(experiment_id, generation, 1, index)
    return np.array(page["items"][0]["chromosome"], dtype=np.float64)


def fetch_candidates(
    client: Client, experiment_id: str, best: Candidate, best_chromosome: np.ndarray,
    last_generation: int, plan: FetchPlan,
) -> tuple[tuple[Candidate, ...], np.ndarray]:  # fmt: skip
    """The stored best, then the fittest distinct chromosomes of the last generations, k in
    all (fewer if the generations hold fewer distinct ones)."""
    first = max(0, last_generation - plan.candidate_generations + 1)
    rows = ranked_rows(
        [
            r
            for g in range(first, last_generation + 1)
            for r in _fitness_rows(client, experiment_id, g)
        ]
    )
    candidates, chromosomes = [best], [best_chromosome]
    for generation, index, fitness in rows:
        if len(candidates) >= plan.candidates:
            break
        chromosome = _chromosome(client, experiment_id, generation, index)
        if len(distinct([*chromosomes, chromosome])) > len(chromosomes):
            candidates.append(Candidate(generation, index, fitness))
            chromosomes.append(chromosome)
    return tuple(candidates), np.stack(chromosomes)


def fetch_generation(client: Client, experiment_id: str, generation: int) -> np.ndarray:
    """Every chromosome of a generation, by index."""
    rows: list[Any] = []
    while True:
        page = client.individuals(experiment_id, generation, INDIVIDUALS_PAGE // 4, len(rows))
        rows.extend(item["chromosome"] for item in page["items"])
        if not page["items"] or len(rows) >= page["total"]:
            return np.array(rows, dtype=np.float64)


def fetch_generation_bests(
    client: Client, experiment_id: str, generations: list[int]
) -> dict[int, np.ndarray]:
    """Each listed generation's fittest chromosome (the lowest index on a tie)."""
    out = {}
    for g in generations:
        generation, index, _ = ranked_rows(_fitness_rows(client, experiment_id, g))[0]
        out[g] = _chromosome(client, experiment_id, generation, index)
    return out


def best_so_far_generations(best: np.ndarray, generations: list[int]) -> dict[int, int]:
    """For each listed generation g, the first generation up to g whose best fitness is the
    highest of generations 0..g: where the best-so-far individual at g was evaluated."""
    return {g: int(np.argmax(best[: g + 1])) for g in generations}


def fetch_best_so_far(
    client: Client, experiment_id: str, best: np.ndarray, generations: list[int]
) -> dict[int, np.ndarray]:
    """Each listed generation's best-so-far chromosome (`best_so_far_generations`)."""
    where = best_so_far_generations(best, generations)
    found = fetch_generation_bests(client, experiment_id, sorted(set(where.values())))
    return {g: found[origin] for g, origin in where.items()}


def fetch(
    client: Client, run: StudyRun, experiment_id: str, plan: FetchPlan | None = None
) -> RunResult:
    """The stored history and best individual of a completed run (and what `plan` asks)."""
    plan = plan or FetchPlan()
    experiment = client.experiment(experiment_id)
    generations = client.generations(experiment_id)["items"]
    best = client.best(experiment_id)
    if best is None or not generations:
        raise StudyError(f"run {run.key} (experiment {experiment_id}) has no stored generations")
    by_generation = sorted(generations, key=lambda g: g["generation"])
    seeds = {g["generation"]: g["seed"] for g in by_generation}
    best_chromosome = np.array(best["chromosome"], dtype=np.float64)
    stored_best = Candidate(int(best["generation"]), int(best["index"]), float(best["fitness"]))
    candidates: tuple[Candidate, ...] = (stored_best,)
    chromosomes = best_chromosome[None]
    last = int(by_generation[-1]["generation"])
    if plan.candidates > 1:
        candidates, chromosomes = fetch_candidates(
            client, experiment_id, stored_best, best_chromosome, last, plan
        )
    samples = plan.samples(last + 1)
    history_best = np.array([g["best"] for g in by_generation], dtype=np.float64)
    sampled: dict[int, np.ndarray] | None = None
    if samples and plan.best_so_far:
        sampled = fetch_best_so_far(client, experiment_id, history_best, samples)
    elif samples:
        sampled = fetch_generation_bests(client, experiment_id, samples)
    return RunResult(
        run=run,
        experiment_id=experiment_id,
        best=history_best,
        mean=np.array([g["mean"] for g in by_generation], dtype=np.float64),
        minimum=np.array([g["min"] for g in by_generation], dtype=np.float64),
        evaluations=sum(int(g["evaluations"]) for g in by_generation),
        best_fitness=float(best["fitness"]),
        best_generation=int(best["generation"]),
        best_index=int(best["index"]),
        best_generation_seed=int(seeds[best["generation"]]),
        best_chromosome=best_chromosome,
        best_copy_fitness=np.array(best["copy_fitness"], dtype=np.float64),
        best_termination=tuple(best["termination"]),
        started_at=experiment["timings"]["started_at"],
        finished_at=experiment["timings"]["finished_at"],
        candidates=candidates,
        candidate_chromosomes=chromosomes,
        generation_bests=sampled,
        generation0=fetch_generation(client, experiment_id, 0) if plan.generation0 else None,
    )


FetchPlans = Callable[[StudyRun], FetchPlan]


def run_study(
    client: Client,
    runs: Sequence[StudyRun],
    progress: Progress | None = None,
    fetch_plan: FetchPlans | None = None,
    cache: RunCache | None = None,
    max_running: int | None = None,
) -> dict[str, RunResult]:
    """Every run's result, by key in the order of `runs`: the cached ones loaded, the rest
    submitted (at most `max_running` unfinished at once; see `submit_and_wait`) and fetched
    (and cached) as each completes."""

    def plan(run: StudyRun) -> FetchPlan:
        return fetch_plan(run) if fetch_plan else FetchPlan()

    results = cache.load(runs, plan) if cache is not None else {}
    todo = [run for run in runs if run.key not in results]
    by_key = {run.key: run for run in todo}

    def done(key: str, experiment_id: str) -> None:
        run = by_key[key]
        results[key] = fetch(client, run, experiment_id, plan(run))
        if cache is not None:
            cache.save(results[key], plan(run))

    submit_and_wait(client, todo, progress, on_done=done, max_running=max_running)
    return {run.key: results[run.key] for run in runs}


@contextmanager
def embedded_client(data_dir: Path | None = None) -> Iterator[Client]:
    """An in-process umevo server (API + coordinator + executor) and a client of it.

    It is `umevo serve` without a socket: the configured storage (SQLite in data_dir by
    default) and executor (local processes, or RQ workers when UMEVO_REDIS_URL is set).
    """
    from fastapi.testclient import TestClient

    from server.app import create_app
    from server.coordinator.background import BackgroundCoordinator
    from server.settings import Settings, get_settings

    settings: Settings = get_settings()
    if data_dir is not None:
        settings = settings.model_copy(update={"data_dir": data_dir})
    app = create_app(settings=settings, coordinator_factory=BackgroundCoordinator)
    with TestClient(app, base_url="http://umevo.embedded") as http:
        token: Any = app.state.api_token
        http.headers["Authorization"] = f"Bearer {token}"
        yield Client(http)
