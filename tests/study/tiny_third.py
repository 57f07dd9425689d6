"""The third edition's study at a tiny budget: every phase (tuning, the family re-tuned per
combination, basic, generality, scaling, seeded, GA against CMA-ES), as few runs as that takes."""

from __future__ import annotations

from dataclasses import replace

from core.study.budgets import (
    THIRD_EDITION_BUDGETS,
    BaselineSearchBudget,
    SearchComparisonBudget,
    TuningBudget,
)

TINY_THIRD = replace(
    THIRD_EDITION_BUDGETS["reduced"],
    population=4,
    copies=2,
    steps=60,
    battery_life_s=1.0,
    basic_generations=4,
    basic_seeds=(1, 2),
    generality_generations=2,
    generality_seeds=(101,),
    validation_episodes=3,
    deaths_episodes=2,
    oracle_episodes=2,
    random_organisers=4,
    selection_candidates=2,
    selection_generations=2,
    selection_episodes=2,
    seeded_seeds=(201,),
    reach_every=2,
    tuning=TuningBudget(
        population=4, generations=2, seeds=1, grid="small", selection_episodes=1, score_episodes=1
    ),
    baseline_search=BaselineSearchBudget(
        random_candidates=2,
        refine_rounds=1,
        refine_batch=2,
        search_episodes=1,
        finalists=1,
        confirm_episodes=2,
    ),
    search_comparison=SearchComparisonBudget(
        seeds=(301, 302), generations=5, score_every=2, selection_episodes=2
    ),
)
