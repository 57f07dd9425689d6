"""Evidence that the UM method works: with a reduced budget the GA improves a lot, discovers
charging on its own (first edition's model), and beats an organiser that only ever runs the
task behaviour (both editions)."""

from __future__ import annotations

import numpy as np
import pytest

from core.editions import first_edition
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.evolution import evolve
from core.rng import generation_seed
from core.spec import ExperimentSpec

CHARGING = 2  # index of B3.1 in the quartet


def _reduced_spec(seed: int) -> ExperimentSpec:
    # The battery lasts 6 s of a 20 s evaluation: a robot that never charges cannot finish.
    # The first edition's model (charging while moving), where this budget discovers charging.
    return first_edition(
        ExperimentSpec(
            seed=seed,
            ga={"population_size": 30, "generations": 40},
            evaluation={"steps": 1000, "copies": 3, "battery_life_s": 6.0},
        )
    )


def _task_only(spec: ExperimentSpec) -> np.ndarray:
    """Utility 1 for the task behaviour B1.1 and -1 for every other one."""
    layout = genome_layout(spec.organiser)
    genes = np.zeros(layout.n_genes)
    for gene in layout.genes:
        if gene.kind == "coefficient" and gene.monomial == "1":
            genes[gene.index] = 1.0 if gene.behaviour == "B1.1" else -1.0
    return genes


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_evolution_improves_discovers_charging_and_beats_task_only(seed):
    spec = _reduced_spec(seed)
    result = evolve(spec)
    first, best = result.history[0], result.best
    assert best.best > 2.5 * first.best

    # The best individual, re-evaluated, charges (an auxiliary behaviour without fitness).
    final = evaluate(spec, best.best_chromosome[None, :], best.seed)
    assert final.behaviour_share[0, CHARGING] > 0.01

    # ...and travels farther than running the task behaviour alone, on fresh seeds too.
    task_only = _task_only(spec)
    for g in range(3):
        seed_g = generation_seed(spec.seed, 1000 + g)
        evolved = evaluate(spec, best.best_chromosome[None, :], seed_g).fitness[0]
        naive = evaluate(spec, task_only[None, :], seed_g).fitness[0]
        assert evolved > naive


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_second_edition_evolution_improves_and_beats_task_only(seed):
    """The second edition's model (charging at rest, own-motion credit) at the same budget: the
    GA still improves a lot and beats the task-only organiser on fresh seeds, but it does not
    reliably discover charging (docs/MODEL.md, "Second-edition model"): the flickering that
    charged while moving no longer pays, and holding B3.x long enough to stop is rarer."""
    spec = ExperimentSpec(
        seed=seed,
        ga={"population_size": 30, "generations": 40},
        evaluation={"steps": 1000, "copies": 3, "battery_life_s": 6.0},
    )
    result = evolve(spec)
    first, best = result.history[0], result.best
    assert best.best > 2.5 * first.best
    task_only = _task_only(spec)
    for g in range(3):
        seed_g = generation_seed(spec.seed, 1000 + g)
        evolved = evaluate(spec, best.best_chromosome[None, :], seed_g).fitness[0]
        naive = evaluate(spec, task_only[None, :], seed_g).fitness[0]
        assert evolved > naive
