"""The search state before a generation, rebuilt from the stored generations before it."""

from __future__ import annotations

import numpy as np

from core.search.protocol import SearchState, search_for
from core.spec import ExperimentSpec
from server.storage import BestSoFar, Storage


def state_before(
    storage: Storage, experiment_id: str, spec: ExperimentSpec, generation: int
) -> tuple[SearchState, BestSoFar | None]:
    """The GA state before ``generation`` and the experiment's best individual by then, as the
    coordinator had them: generations 0..generation-1 told again from storage."""
    search = search_for(spec)
    state: SearchState = search.initial_state(spec)
    best: BestSoFar | None = None
    for g in range(generation):
        fitness = storage.get_fitness(experiment_id, g)
        state = search.tell(spec, state, storage.get_chromosomes(experiment_id, g), fitness)
        index = int(np.argmax(fitness))
        if best is None or fitness[index] > best.fitness:
            best = BestSoFar(float(fitness[index]), g, index)
    return state, best
