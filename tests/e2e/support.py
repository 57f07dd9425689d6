"""A reference run computed with nothing but core's ask/tell and evaluate, and a reader of
what the service stored, so tests can compare them bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np

from core.evaluation.evaluate import evaluate
from core.rng import generation_seed
from core.search.protocol import search_for
from core.spec import ExperimentSpec
from server.storage import Storage

SPEC: dict[str, Any] = {
    "name": "e2e",
    "seed": 3,
    "ga": {"population_size": 8, "generations": 4},
    "evaluation": {"copies": 2, "steps": 120, "battery_life_s": 1.5},
}

#: The same run searched by CMA-ES (sep-CMA: the quartet's 282 genes are above 100).
CMA_SPEC: dict[str, Any] = {**SPEC, "name": "e2e-cma", "search": {"algorithm": "cma-es"}}

Generations = list[tuple[np.ndarray, np.ndarray]]


def reference_run(spec_json: dict[str, Any] = SPEC) -> Generations:
    """(chromosomes, fitness) per generation, computed in this process without a service."""
    spec = ExperimentSpec.model_validate(spec_json)
    search = search_for(spec)
    state = search.initial_state(spec)
    out: Generations = []
    while not state.stopped:
        population = search.ask(spec, state)
        fitness = evaluate(spec, population, generation_seed(spec.seed, state.generation)).fitness
        out.append((population, fitness))
        state = search.tell(spec, state, population, fitness)
    return out


def stored_run(storage: Storage, experiment_id: str) -> Generations:
    out: Generations = []
    for record in storage.generation_history(experiment_id):
        individuals = storage.get_individuals(experiment_id, record.generation)
        out.append(
            (
                np.array([i.chromosome for i in individuals]),
                np.array([i.fitness for i in individuals], dtype=np.float64),
            )
        )
    return out


def assert_same_run(got: Generations, want: Generations) -> None:
    assert len(got) == len(want), f"{len(got)} generations stored, {len(want)} expected"
    for g, ((chromosomes, fitness), (ref_chromosomes, ref_fitness)) in enumerate(
        zip(got, want, strict=True)
    ):
        assert chromosomes.tobytes() == ref_chromosomes.tobytes(), (
            f"chromosomes differ in generation {g}"
        )
        assert fitness.tobytes() == ref_fitness.tobytes(), f"fitness differs in generation {g}"
