"""The GA state before a generation, rebuilt from the stored generations before it."""

from __future__ import annotations

import numpy as np

from core.evaluation.organiser import genome_layout
from core.ga import GAState, initial_state, tell
from core.spec import ExperimentSpec
from server.storage import BestSoFar, Storage


def state_before(
    storage: Storage, experiment_id: str, spec: ExperimentSpec, generation: int
) -> tuple[GAState, BestSoFar | None]:
    """The GA state before ``generation`` and the experiment's best individual by then, as the
    coordinator had them: generations 0..generation-1 told again from storage."""
    state = initial_state(spec.ga, genome_layout(spec.organiser).n_genes, spec.seed)
    best: BestSoFar | None = None
    for g in range(generation):
        fitness = storage.get_fitness(experiment_id, g)
        state = tell(spec.ga, state, storage.get_chromosomes(experiment_id, g), fitness)
        index = int(np.argmax(fitness))
        if best is None or fitness[index] > best.fitness:
            best = BestSoFar(float(fitness[index]), g, index)
    return state, best
