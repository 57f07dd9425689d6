"""An in-process evolution loop: ask -> evaluate -> tell until the search stops.

The service's coordinator runs the same steps with persistence between them; this loop is
for `umevo run` without storage, tests and studies. `evaluate_batch` lets a caller spread a
generation over processes: results do not depend on how it is split.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.evaluation.evaluate import EvaluationResult, evaluate
from core.rng import generation_seed
from core.search.ga import ask_spec
from core.search.protocol import SearchState, search_for
from core.search.ranges import gene_ranges
from core.spec import ExperimentSpec

__all__ = [
    "EvaluateFn",
    "EvolutionResult",
    "GenerationSummary",
    "ask_spec",
    "evolve",
    "gene_ranges",
    "summarise",
]

EvaluateFn = Callable[[ExperimentSpec, np.ndarray, int], EvaluationResult]


@dataclass(frozen=True)
class GenerationSummary:
    generation: int
    seed: int
    best: float
    mean: float
    min: float
    std: float
    best_index: int
    best_chromosome: np.ndarray
    behaviour_share: np.ndarray  # mean share of steps per available behaviour


@dataclass(frozen=True)
class EvolutionResult:
    spec: ExperimentSpec
    history: tuple[GenerationSummary, ...]
    state: SearchState

    @property
    def best(self) -> GenerationSummary:
        """The generation whose best individual scored highest (first on ties)."""
        return max(self.history, key=lambda g: g.best)


def summarise(
    generation: int, seed: int, population: np.ndarray, result: EvaluationResult
) -> GenerationSummary:
    fitness = result.fitness
    best = int(np.argmax(fitness))
    return GenerationSummary(
        generation=generation,
        seed=seed,
        best=float(fitness[best]),
        mean=float(fitness.mean()),
        min=float(fitness.min()),
        std=float(fitness.std()),
        best_index=best,
        best_chromosome=population[best].copy(),
        behaviour_share=result.behaviour_share.mean(axis=0),
    )


def evolve(
    spec: ExperimentSpec,
    on_generation: Callable[[GenerationSummary], None] | None = None,
    evaluate_batch: EvaluateFn = evaluate,
) -> EvolutionResult:
    """Run the spec's search (the GA or CMA-ES) to its stop; every number is a pure function
    of the spec."""
    search = search_for(spec)
    state = search.initial_state(spec)
    history: list[GenerationSummary] = []
    while not state.stopped:
        g = state.generation
        population = search.ask(spec, state)
        seed = generation_seed(spec.seed, g)
        result = evaluate_batch(spec, population, seed)
        state = search.tell(spec, state, population, result.fitness)
        summary = summarise(g, seed, population, result)
        history.append(summary)
        if on_generation is not None:
            on_generation(summary)
    return EvolutionResult(spec=spec, history=tuple(history), state=state)
