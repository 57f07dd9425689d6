"""The study's budgets: how many runs, how long, at each budget and edition.

`full` is the paper's Table I; `reduced` runs in a few minutes on two cores yet exercises every
part of the study. `FIRST_EDITION_BUDGETS` are the first edition's, unchanged; `BUDGETS` the
second edition's (the default).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any, Literal

BudgetName = Literal["reduced", "full"]
Edition = Literal[1, 2]
EDITIONS: tuple[Edition, ...] = (1, 2)


@dataclass(frozen=True)
class TuningBudget:
    """The tuning study (core/study/tuning.py): short GA runs per search setting, scored on
    tuning environments only."""

    population: int
    generations: int
    seeds: int  # GA runs per setting (spec seeds from core.study.environments.tuning_run_seed)
    grid: Literal["small", "large"]
    selection_episodes: int  # tuning episodes that pick each run's organiser ...
    score_episodes: int  # ... and the other tuning episodes that score it


@dataclass(frozen=True)
class Budget:
    """How much of the study to run; `full` is the paper's Table I."""

    name: BudgetName
    population: int
    copies: int
    steps: int
    battery_life_s: float
    basic_generations: int
    basic_seeds: tuple[int, ...]
    generality_generations: int
    generality_seeds: tuple[int, ...]
    validation_episodes: int
    random_organisers: int
    edition: Edition = 2
    # Selection of the reported organiser (core/study/selection.py); 1 = the stored best.
    selection_candidates: int = 1
    selection_generations: int = 5
    selection_episodes: int = 0
    # The hand-coded baseline re-tuned on this many tuning environments (0: the default rule).
    baseline_tuning_episodes: int = 0
    # Seeds of the GA seeded with the hand-coded organiser (basic quartet, measure I).
    seeded_seeds: tuple[int, ...] = ()
    # Every n-th generation's best of the basic measure-I runs is scored on the selection
    # environments against the hand-coded organiser (0: not measured).
    reach_every: int = 0
    tuning: TuningBudget | None = None
    # The deaths analysis (data.json `deaths`, server/study/deaths.py) on this many broader-
    # validation episodes (0: not made; the first and second editions have none).
    deaths_episodes: int = 0

    def describe(self) -> dict[str, Any]:
        out = {
            "name": self.name,
            "population": self.population,
            "copies": self.copies,
            "steps": self.steps,
            "battery_life_s": self.battery_life_s,
            "basic_generations": self.basic_generations,
            "basic_seeds": list(self.basic_seeds),
            "generality_generations": self.generality_generations,
            "generality_seeds": list(self.generality_seeds),
            "validation_episodes": self.validation_episodes,
            "random_organisers": self.random_organisers,
        }
        if self.edition == 1:
            return out  # the first edition's data.json, unchanged
        return (
            out
            | {
                "edition": self.edition,
                "selection_candidates": self.selection_candidates,
                "selection_generations": self.selection_generations,
                "selection_episodes": self.selection_episodes,
                "baseline_tuning_episodes": self.baseline_tuning_episodes,
                "seeded_seeds": list(self.seeded_seeds),
                "reach_every": self.reach_every,
                "tuning": asdict(self.tuning) if self.tuning else None,
            }
            | ({"deaths_episodes": self.deaths_episodes} if self.deaths_episodes else {})
        )


FIRST_EDITION_BUDGETS: dict[BudgetName, Budget] = {
    # Table I (N = 100, G = 500, N_e = 5, T = 2000, dt = 20 ms); 200 generations for VI-A.
    "full": Budget(
        name="full",
        population=100,
        copies=5,
        steps=2000,
        battery_life_s=20.0,
        basic_generations=500,
        basic_seeds=(1, 2, 3, 4, 5),
        generality_generations=200,
        generality_seeds=(1, 2),
        validation_episodes=20,
        random_organisers=100,
    ),
    # A few minutes on two cores: the same study, shorter runs. The battery lasts 8 s of the
    # 20 s evaluation, so charging is still needed to survive.
    "reduced": Budget(
        name="reduced",
        population=30,
        copies=3,
        steps=1000,
        battery_life_s=8.0,
        basic_generations=40,
        basic_seeds=(1, 2),
        generality_generations=15,
        generality_seeds=(1, 2),
        validation_episodes=8,
        random_organisers=30,
    ),
}
FIRST_EDITION_BUDGETS = {k: replace(b, edition=1) for k, b in FIRST_EDITION_BUDGETS.items()}

#: The second edition (the default): at least 10 seeds per basic run (measures I and II) and 5
#: per combination and scaling run; the reported organiser selected, the baseline re-tuned,
#: the seeded GA and the tuning study.
BUDGETS: dict[BudgetName, Budget] = {
    "full": replace(
        FIRST_EDITION_BUDGETS["full"],
        edition=2,
        basic_seeds=tuple(range(1, 11)),
        generality_seeds=tuple(range(1, 6)),
        selection_candidates=10,
        selection_generations=5,
        selection_episodes=10,
        baseline_tuning_episodes=16,
        # 10 seeds: with 5 the exact signed-rank test cannot go below p = 0.0625, so even a GA
        # that improves on the designer in every run could not show it.
        seeded_seeds=tuple(range(1, 11)),
        reach_every=10,
        tuning=TuningBudget(
            population=100,
            generations=100,
            seeds=3,
            grid="large",
            selection_episodes=5,
            score_episodes=10,
        ),
    ),
    # A few minutes on two cores, yet every part of the study runs.
    "reduced": replace(
        FIRST_EDITION_BUDGETS["reduced"],
        edition=2,
        basic_seeds=(1, 2, 3),
        selection_candidates=5,
        selection_generations=3,
        selection_episodes=4,
        baseline_tuning_episodes=8,
        seeded_seeds=(1,),
        reach_every=5,
        tuning=TuningBudget(
            population=20,
            generations=10,
            seeds=2,
            grid="small",
            selection_episodes=2,
            score_episodes=4,
        ),
    ),
}


def budget_for(name: BudgetName, edition: Edition = 2) -> Budget:
    """The budget `name` of an edition (1: the first edition exactly)."""
    if edition not in EDITIONS:
        raise ValueError(f"edition={edition!r} is not one of {list(EDITIONS)}; pick 1 or 2")
    return (FIRST_EDITION_BUDGETS if edition == 1 else BUDGETS)[name]
