"""The study's budgets: how many runs, how long, at each budget and edition.

`full` is the paper's Table I; `reduced` runs in a few minutes on two cores yet exercises every
part of the study. `FIRST_EDITION_BUDGETS` are the first edition's, unchanged; `BUDGETS` the
second edition's; `THIRD_EDITION_BUDGETS` the third edition's (issue 23), the default
(`DEFAULT_EDITION`): `budget_for(name, 3)`; `EDITIONS` lists the editions `umevo study paper`
runs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any, Literal

BudgetName = Literal["reduced", "full"]
Edition = Literal[1, 2, 3]
#: The editions `umevo study paper` regenerates (the third: server/study/third_edition.py).
EDITIONS: tuple[Edition, ...] = (1, 2, 3)
PLANNED_EDITIONS: tuple[Edition, ...] = (1, 2, 3)
#: The edition `umevo study paper` and `umevo study spec` run when none is named.
DEFAULT_EDITION: Edition = 3
GeneralityFamily = Literal["per-combination", "pooled"]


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
class BaselineSearchBudget:
    """Re-tuning the hand-coded family per combination (core/study/baseline_search.py) on
    tuning environments only: a seeded random search, then local refinement of the best, then
    the finalists (the first-edition rule always among them) re-scored on fresh tuning
    environments. Its robot-steps are at least 10 % of one basic GA run's (a test checks it)."""

    random_candidates: int  # drawn uniformly in the family's box (the old rule added to them)
    refine_rounds: int  # rounds of local refinement around the incumbent ...
    refine_batch: int  # ... each this many perturbations of it
    search_episodes: int  # tuning environments every candidate is scored on
    finalists: int  # the best candidates (the old rule added) re-scored on ...
    confirm_episodes: int  # ... this many further tuning environments, which pick the rule


@dataclass(frozen=True)
class SearchComparisonBudget:
    """The GA against CMA-ES at equal evaluations (issue 23 item 3), basic quartet, measure I:
    both arms on the same spec seeds (paired), every `score_every`-th generation's best scored
    on `selection_episodes` selection environments."""

    seeds: tuple[int, ...]
    generations: int
    score_every: int
    selection_episodes: int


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
    # Third edition (issue 23): the re-tuned hand-coded family, the GA against CMA-ES, and how
    # the generality family is tested (per combination with Holm, or one pooled test), each
    # fixed before the run (core/study/power.py says whether it can reach significance).
    baseline_search: BaselineSearchBudget | None = None
    search_comparison: SearchComparisonBudget | None = None
    generality_family: GeneralityFamily = "per-combination"
    # Every n-th generation's best of the basic measure-I runs is scored on the selection
    # environments against the hand-coded organiser (0: not measured).
    reach_every: int = 0
    tuning: TuningBudget | None = None
    # The deaths analysis and broader validation (data.json `deaths`, server/study/deaths.py)
    # on this many broad_validation episodes, start poses drawn per episode, in the default and
    # the held-out arena (0: not made; the first and second editions have none).
    deaths_episodes: int = 0
    # The oracle organiser (data.json `oracle`, server/study/oracle.py): each headroom arm's
    # oracle, evolved and re-tuned hand-coded organisers on this many broad_validation
    # episodes (0: not measured; the first and second editions have none).
    oracle_episodes: int = 0

    def describe(self) -> dict[str, Any]:
        if self.edition >= 3:  # the second edition's keys (edition 3 in place), then its own
            return replace(self, edition=2).describe() | self._third_edition()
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
        return out | {
            "edition": self.edition,
            "selection_candidates": self.selection_candidates,
            "selection_generations": self.selection_generations,
            "selection_episodes": self.selection_episodes,
            "baseline_tuning_episodes": self.baseline_tuning_episodes,
            "seeded_seeds": list(self.seeded_seeds),
            "reach_every": self.reach_every,
            "tuning": asdict(self.tuning) if self.tuning else None,
        }

    def _third_edition(self) -> dict[str, Any]:
        comparison = self.search_comparison
        return {
            "edition": self.edition,
            "baseline_search": asdict(self.baseline_search) if self.baseline_search else None,
            "search_comparison": asdict(comparison) | {"seeds": list(comparison.seeds)}
            if comparison
            else None,
            "generality_family": self.generality_family,
            "deaths_episodes": self.deaths_episodes,
            "oracle_episodes": self.oracle_episodes,
        }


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

#: The second edition: at least 10 seeds per basic run (measures I and II) and 5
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


#: Spec seeds of the third edition's runs: each group on seeds of its own, so that no two
#: groups share a training environment (the second edition's seeded runs shared seeds 1-10
#: with basic/I, and its generality runs seeds 1-5). All lie below MAX_RUN_SEED (9999).
THIRD_EDITION_SEEDS = {"basic": 1, "generality": 101, "seeded": 201, "search_comparison": 301}


def _seeds(group: str, n: int) -> tuple[int, ...]:
    first = THIRD_EDITION_SEEDS[group]
    return tuple(range(first, first + n))


#: The third edition (issue 23), data only. Full: 10 seeds per generality combination, so
#: that Holm over the 16 combinations can reach 0.05 with the exact signed-rank test (with 5
#: the smallest Holm p is 16 x 2^-4 = 1; with 10 it is 16 x 2^-9 = 0.031); 50 validation
#: episodes; the re-tuned family at 10.9 % of one basic GA run's robot-steps per combination.
#: Reduced: CI-size; with 3 seeds per combination the per-combination family cannot decide,
#: so its generality test is the pooled one, named here before the run.
THIRD_EDITION_BUDGETS: dict[BudgetName, Budget] = {
    "full": replace(
        BUDGETS["full"],
        edition=3,
        basic_seeds=_seeds("basic", 10),
        generality_seeds=_seeds("generality", 10),
        seeded_seeds=_seeds("seeded", 10),
        validation_episodes=50,
        deaths_episodes=50,
        oracle_episodes=50,
        baseline_tuning_episodes=0,  # the family search below replaces the second edition's grid
        baseline_search=BaselineSearchBudget(
            random_candidates=160,
            refine_rounds=10,
            refine_batch=16,
            search_episodes=16,
            finalists=8,
            confirm_episodes=32,
        ),
        search_comparison=SearchComparisonBudget(
            seeds=_seeds("search_comparison", 10),
            generations=1000,
            score_every=50,
            selection_episodes=10,
        ),
        generality_family="per-combination",
    ),
    "reduced": replace(
        BUDGETS["reduced"],
        edition=3,
        basic_seeds=_seeds("basic", 3),
        generality_seeds=_seeds("generality", 3),
        seeded_seeds=_seeds("seeded", 1),
        validation_episodes=12,
        deaths_episodes=12,
        # 4 of the 12 validation episodes: an oracle episode costs ~270 look-ahead steps per
        # executed step (docs/MODEL.md sect. 13), so CI's reduced run stays within a minute.
        oracle_episodes=4,
        baseline_tuning_episodes=0,
        baseline_search=BaselineSearchBudget(
            random_candidates=16,
            refine_rounds=2,
            refine_batch=8,
            search_episodes=4,
            finalists=4,
            confirm_episodes=8,
        ),
        search_comparison=SearchComparisonBudget(
            seeds=_seeds("search_comparison", 2),
            generations=40,
            score_every=10,
            selection_episodes=4,
        ),
        generality_family="pooled",
    ),
}


def budget_for(name: BudgetName, edition: Edition = DEFAULT_EDITION) -> Budget:
    """The budget `name` of an edition (1: the first edition exactly; 2: the second; 3: the
    third, the default)."""
    if edition not in PLANNED_EDITIONS:
        raise ValueError(
            f"edition={edition!r} is not one of {list(PLANNED_EDITIONS)}; pick 1, 2 or 3"
        )
    tables = {1: FIRST_EDITION_BUDGETS, 2: BUDGETS, 3: THIRD_EDITION_BUDGETS}
    return tables[edition][name]
