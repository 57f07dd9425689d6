"""Fixtures: a fresh app on its own SQLite database per test, a seeded generation, another
process's storage on the same database, and a hand-moved clock for the read cache."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from core.evaluation.evaluate import EvaluationResult, evaluate
from core.evaluation.organiser import genome_layout
from core.rng import generation_seed
from core.sim.env import TERMINATION_NAMES
from core.spec import ExperimentSpec
from server.api.read_cache import ReadCache
from server.app import create_app
from server.settings import Settings
from server.storage import BestSoFar, EvaluationRecord, GenerationStats, SqlStorage, Storage

TOKEN = "t0k"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def tiny_spec(**overrides: Any) -> dict[str, Any]:
    """A spec small enough to evaluate in milliseconds."""
    spec: dict[str, Any] = {
        "name": "tiny",
        "seed": 3,
        "evaluation": {"steps": 50, "copies": 2},
        "ga": {"population_size": 4, "generations": 5},
    }
    spec.update(overrides)
    return spec


@pytest.fixture
def make_client(tmp_path: Path) -> Iterator[Callable[..., TestClient]]:
    """Start an app with Settings(data_dir=tmp_path, api_token=TOKEN, **overrides)."""
    opened: list[TestClient] = []

    def make(**overrides: Any) -> TestClient:
        values: dict[str, Any] = {"data_dir": tmp_path, "api_token": TOKEN, "workers": 2}
        values.update(overrides)
        client = TestClient(create_app(settings=Settings(**values), coordinator_factory=None))
        client.__enter__()
        opened.append(client)
        return client

    yield make
    for client in reversed(opened):
        client.__exit__(None, None, None)


@pytest.fixture
def client(make_client: Callable[..., TestClient]) -> TestClient:
    return make_client()


def submit(
    client: TestClient, spec: dict[str, Any] | None = None, headers: dict[str, str] | None = None
) -> str:
    """POST a spec (default: tiny) with the test token; return the new experiment's id."""
    response = client.post("/experiments", json=spec or tiny_spec(), headers=headers or AUTH)
    assert response.status_code == 201, response.text
    experiment_id: str = response.json()["id"]
    return experiment_id


def storage_of(client: TestClient) -> Storage:
    """The storage the running app built (to seed what only the coordinator writes)."""
    app: Any = client.app
    storage: Storage = app.state.storage
    return storage


@dataclass
class Seeded:
    experiment_id: str
    spec: ExperimentSpec
    seed: int
    chromosomes: np.ndarray
    result: EvaluationResult
    best_index: int


def seed_generation(storage: Storage, experiment_id: str, spec: ExperimentSpec) -> Seeded:
    """Store generation 0 with really evaluated chromosomes, as the coordinator would."""
    n_genes = genome_layout(spec.organiser).n_genes
    chromosomes = np.random.default_rng(0).uniform(-1, 1, (spec.ga.population_size, n_genes))
    seed = generation_seed(spec.seed, 0)
    storage.start_generation(experiment_id, 0, seed, chromosomes, batch_size=2)
    result = evaluate(spec, chromosomes, seed)
    records = [
        EvaluationRecord(
            index=i,
            fitness=float(result.fitness[i]),
            copy_fitness=result.copy_fitness[i],
            # The shapes the coordinator stores (server/coordinator/coordinator.py).
            termination={
                "reason": [TERMINATION_NAMES[int(code)] for code in result.termination[i]],
                "step": result.termination_step[i].tolist(),
            },
            behaviour_share=dict(
                zip(result.behaviours, result.behaviour_share[i].tolist(), strict=True)
            ),
        )
        for i in range(len(chromosomes))
    ]
    assert storage.record_results(experiment_id, 0, records, worker="test") == len(records)
    best = int(np.argmax(result.fitness))
    storage.complete_generation(
        experiment_id,
        0,
        GenerationStats.from_fitness(result.fitness, wall_s=0.5),
        ga_state={},
        best=BestSoFar(fitness=float(result.fitness[best]), generation=0, index=best),
    )
    return Seeded(experiment_id, spec, seed, chromosomes, result, best)


@pytest.fixture
def seeded(client: TestClient) -> Seeded:
    spec = tiny_spec()
    experiment_id = submit(client, spec)
    return seed_generation(storage_of(client), experiment_id, ExperimentSpec.model_validate(spec))


class ReadClock:
    """A clock that moves only when a test moves it (``now``, seconds)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def hold_read_cache_clock(client: TestClient) -> ReadClock:
    """Give the running app a read cache (server/api/read_cache.py) on a clock the test moves:
    a kept answer then expires only when the test says so, or when a write moves the epoch."""
    app: Any = client.app
    clock = ReadClock()
    app.state.read_cache = ReadCache(app.state.storage.write_epoch, clock=clock)
    return clock


@pytest.fixture
def other_process(client: TestClient) -> Iterator[SqlStorage]:
    """A second storage on the app's database, as another process (a separate coordinator, a
    second server) has: its writes do not move the app's write epoch."""
    app: Any = client.app
    settings: Settings = app.state.settings
    storage = SqlStorage.from_url(settings.resolved_database_url())
    yield storage
    storage.close()
