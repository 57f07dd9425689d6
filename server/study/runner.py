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
from typing import Any

import numpy as np

from core.study.plan import StudyRun
from server.client import FINAL_STATUSES, Client

POLL_INTERVAL_S = 1.0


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


Progress = Callable[[int, int, int], None]  # (generations done, generations in all, runs done)


def submit_all(client: Client, runs: Sequence[StudyRun]) -> dict[str, str]:
    """Submit every run (idempotently); returns run key -> experiment id."""
    ids = {}
    for run in runs:
        created = client.submit(run.spec.model_dump(mode="json"), run.idempotency_key())
        ids[run.key] = created["id"]
    return ids


def wait_all(
    client: Client,
    runs: Sequence[StudyRun],
    ids: dict[str, str],
    progress: Progress | None = None,
    poll_interval_s: float = POLL_INTERVAL_S,
) -> None:
    """Block until every run has completed; a failed or cancelled run stops the study."""
    total = sum(run.spec.ga.generations for run in runs)
    pending = {run.key for run in runs}
    done_generations = dict.fromkeys(pending, 0)
    while True:
        for key in sorted(pending):
            experiment = client.experiment(ids[key])
            done_generations[key] = experiment["current_generation"]
            status = experiment["status"]
            if status in FINAL_STATUSES:
                if status != "completed":
                    raise StudyError(
                        f"run {key} (experiment {ids[key]}) ended {status}: "
                        f"{experiment.get('error') or 'no error recorded'}; see "
                        f"'umevo status {ids[key]}'. Fix the cause and run the study again: "
                        "completed runs are reused"
                    )
                done_generations[key] = experiment["generations"]
                pending.discard(key)
        if progress is not None:
            progress(sum(done_generations.values()), total, len(runs) - len(pending))
        if not pending:
            return
        time.sleep(poll_interval_s)


def fetch(client: Client, run: StudyRun, experiment_id: str) -> RunResult:
    """The stored history and best individual of a completed run."""
    experiment = client.experiment(experiment_id)
    generations = client.generations(experiment_id)["items"]
    best = client.best(experiment_id)
    if best is None or not generations:
        raise StudyError(f"run {run.key} (experiment {experiment_id}) has no stored generations")
    by_generation = sorted(generations, key=lambda g: g["generation"])
    seeds = {g["generation"]: g["seed"] for g in by_generation}
    return RunResult(
        run=run,
        experiment_id=experiment_id,
        best=np.array([g["best"] for g in by_generation], dtype=np.float64),
        mean=np.array([g["mean"] for g in by_generation], dtype=np.float64),
        minimum=np.array([g["min"] for g in by_generation], dtype=np.float64),
        evaluations=sum(int(g["evaluations"]) for g in by_generation),
        best_fitness=float(best["fitness"]),
        best_generation=int(best["generation"]),
        best_index=int(best["index"]),
        best_generation_seed=int(seeds[best["generation"]]),
        best_chromosome=np.array(best["chromosome"], dtype=np.float64),
        best_copy_fitness=np.array(best["copy_fitness"], dtype=np.float64),
        best_termination=tuple(best["termination"]),
        started_at=experiment["timings"]["started_at"],
        finished_at=experiment["timings"]["finished_at"],
    )


def run_study(
    client: Client, runs: Sequence[StudyRun], progress: Progress | None = None
) -> dict[str, RunResult]:
    ids = submit_all(client, runs)
    wait_all(client, runs, ids, progress)
    return {run.key: fetch(client, run, ids[run.key]) for run in runs}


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
