"""Genetic algorithm (paper Section V-A): config, pure operators, and ask/tell with state."""

from core.ga.algorithm import (
    GA_STREAM_TAG,
    STATE_FORMAT,
    GAState,
    StopReason,
    ask,
    generation_rng,
    initial_state,
    run,
    tell,
)
from core.ga.config import MAX_GENES, GAConfig
from core.ga.operators import (
    GeneRanges,
    creep_mutation,
    gaussian_mutation,
    initial_population,
    initial_population_in,
    single_point_crossover,
    tournament_contestants,
    tournament_select,
    tournament_winners,
)

__all__ = [
    "GA_STREAM_TAG",
    "MAX_GENES",
    "STATE_FORMAT",
    "GAConfig",
    "GAState",
    "GeneRanges",
    "StopReason",
    "ask",
    "creep_mutation",
    "gaussian_mutation",
    "generation_rng",
    "initial_population",
    "initial_population_in",
    "initial_state",
    "run",
    "single_point_crossover",
    "tell",
    "tournament_contestants",
    "tournament_select",
    "tournament_winners",
]
