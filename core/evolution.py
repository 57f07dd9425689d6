"""An in-process evolution loop: ask -> evaluate -> tell until the GA stops.

The service's coordinator runs the same steps with persistence between them; this loop is
for `umevo run` without storage, tests and studies. `evaluate_batch` lets a caller spread a
generation over processes: results do not depend on how it is split.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from core.evaluation.evaluate import EvaluationResult, evaluate
from core.evaluation.organiser import genome_layout
from core.ga import GAState, GeneRanges, ask, initial_state, tell
from core.rng import generation_seed
from core.spec import ExperimentSpec
from core.um.encoding import log_rate_range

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
    state: GAState

    @property
    def best(self) -> GenerationSummary:
        """The generation whose best individual scored highest (first on ties)."""
        return max(self.history, key=lambda g: g.best)


@lru_cache(maxsize=64)
def gene_ranges(spec: ExperimentSpec) -> GeneRanges:
    """Each gene's initial interval under `spec` (docs/MODEL.md, "Search options").

    Coefficients: [-ga.init_range, ga.init_range]. b1, b2 and a linear b3:
    [-a, a] with a = ga.abstract_init_range, or init_range when that is None. A log-encoded
    b3: [ln(1/T), ln(1/dt)], time constants from the evaluation's length T to one step."""
    layout = genome_layout(spec.organiser)
    ga, ev = spec.ga, spec.evaluation
    abstract = ga.init_range if ga.abstract_init_range is None else ga.abstract_init_range
    low = np.full(layout.n_genes, -ga.init_range)
    high = np.full(layout.n_genes, ga.init_range)
    log_rates = log_rate_range(ev.dt_s, max(ev.steps, 2) * ev.dt_s)
    for gene in layout.genes:
        if gene.kind != "abstract":
            continue
        if gene.b_index == 3 and layout.rate_encoding == "log":
            low[gene.index], high[gene.index] = log_rates
        else:
            low[gene.index], high[gene.index] = -abstract, abstract
    return GeneRanges(low, high)


def ask_spec(spec: ExperimentSpec, state: GAState) -> np.ndarray:
    """The GA's population of `state.generation` for `spec`, with the spec's gene ranges.

    Every caller that evolves a spec (this loop, the service's coordinator) asks through
    here, so the search options of the spec apply everywhere alike."""
    return ask(spec.ga, state, gene_ranges(spec))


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
    """Run the spec's GA to its stop; every number is a pure function of the spec."""
    layout = genome_layout(spec.organiser)
    state = initial_state(spec.ga, layout.n_genes, spec.seed)
    history: list[GenerationSummary] = []
    while not state.stopped:
        g = state.generation
        population = ask_spec(spec, state)
        seed = generation_seed(spec.seed, g)
        result = evaluate_batch(spec, population, seed)
        state = tell(spec.ga, state, population, result.fitness)
        summary = summarise(g, seed, population, result)
        history.append(summary)
        if on_generation is not None:
            on_generation(summary)
    return EvolutionResult(spec=spec, history=tuple(history), state=state)
