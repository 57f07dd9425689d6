"""Re-tuning the hand-coded family per behaviour combination, on tuning environments only.

For each combination of the generality study (B1.x, B2.x, B3.x, B4.x) the parameters of the
hand-coded family (`core.study.rule_family`) are searched in three phases, all scored by
measure I (the generality study's) with the spec's own model:

1. **random search**: the first-edition rule and `random_candidates` rules drawn uniformly in
   the unit cube of `SEARCH_BOX`, each scored on the same `search_episodes` tuning
   environments (common random numbers: every candidate meets the same obstacles);
2. **local refinement**: `refine_rounds` rounds of `refine_batch` Gaussian perturbations of the
   incumbent (sigma 0.2 of the box, halved after a round without improvement);
3. **confirmation**: the `finalists` best of all scored rules and the incumbents (the
   first-edition rule first, so it wins ties, then the second edition's re-tuned rule)
   re-scored on `confirm_episodes` further tuning environments; the best there is the
   re-tuned rule. Picking on fresh episodes takes the winner's curse of phases 1-2 out of the
   reported tuning score, and since the incumbents are finalists, the re-tuned rule scores at
   least as well as each of them on the episodes that chose it: the baseline can only get
   stronger.

The draws come from `SeedSequence([STUDY_SEED, crc32("baseline search <code>")])`, so the
result is a pure function of the spec, the budget and the study seed. Its cost is counted in
robot-steps as `core/study/cost.py` counts: every scored rule x episode x copy x step (an upper
bound: a terminated robot stops early), returned with the result beside one basic GA run's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from core.spec import ExperimentSpec
from core.study.baselines import HandCodedRule
from core.study.budgets import BaselineSearchBudget, Budget
from core.study.environments import STUDY_SEED, tuning_seeds
from core.study.plan import (
    QUARTET,
    combination_code,
    edition_overrides,
    generality_combinations,
    make_spec,
)
from core.study.rule_family import SEARCH_BOX, FamilyRule, family_chromosome, from_unit, to_unit
from core.study.statistics import rng_for

#: Tuning environments of the family search start here (the GA tuning study and the
#: second edition's grid use the first few hundred), so the search meets episodes of its own.
SEARCH_EPISODE_OFFSET = 10_000
INITIAL_SIGMA = 0.2  # of the unit cube
#: The rules the family search must beat, always finalists: the first-edition rule, and the
#: second edition's full-budget re-tuned rule (docs/results/edition-2/full, `hand_coded_rule`).
INCUMBENTS: tuple[FamilyRule, ...] = (
    FamilyRule.from_rule(HandCodedRule()),
    FamilyRule.from_rule(HandCodedRule(0.35, 0.5, 0.02, 20.0)),
)


@dataclass(frozen=True)
class BaselineSearchJob:
    """The re-tuning of one combination: its spec (model, copies, steps) and budget."""

    code: str  # e.g. "1212"
    behaviours: tuple[str, ...]
    spec: ExperimentSpec
    budget: BaselineSearchBudget
    ga_run_robot_steps: int  # one basic GA run of the same budget (the longest of the study)

    @property
    def planned_robot_steps(self) -> int:
        b, ev = self.budget, self.spec.evaluation
        n = len(INCUMBENTS)
        scored = n + b.random_candidates + b.refine_rounds * b.refine_batch
        episodes = scored * b.search_episodes + (b.finalists + n) * b.confirm_episodes
        return episodes * ev.copies * ev.steps


def baseline_search_plan(
    budget: Budget, search: Mapping[str, Any] | None = None
) -> list[BaselineSearchJob]:
    """One job per generality combination (none where the budget has no family search);
    `search`: the GA options of the runs, whose encoding the chromosomes must use."""
    if budget.baseline_search is None:
        return []
    overrides = edition_overrides(budget, search)
    basic = make_spec(budget, "basic", QUARTET, budget.basic_generations, 1, overrides=overrides)
    jobs = []
    for combo in generality_combinations():
        code = combination_code(combo)
        name = f"study-{budget.name}/baseline-search/{code}"
        spec = make_spec(budget, name, combo, budget.generality_generations, 1, overrides=overrides)
        jobs.append(
            BaselineSearchJob(code, combo, spec, budget.baseline_search, basic.robot_steps())
        )
    return jobs


@dataclass(frozen=True)
class BaselineSearchResult:
    """The re-tuned rule of one combination, with what it cost."""

    code: str
    behaviours: tuple[str, ...]
    rule: FamilyRule
    untuned: FamilyRule
    tuning_score: float  # the re-tuned rule's measure I on the confirmation episodes
    untuned_tuning_score: float  # the first-edition rule's there
    incumbent_scores: tuple[float, ...]  # each of INCUMBENTS' there
    search_score: float  # the re-tuned rule's measure I on the search episodes
    scored: int  # rules scored on the search episodes
    search_episodes: int
    confirm_episodes: int
    finalists: int  # rules scored on the confirmation episodes
    robot_steps: int
    ga_run_robot_steps: int

    def describe(self) -> dict[str, Any]:
        """data.json `baselines.combinations.<code>`."""
        return {
            "behaviours": list(self.behaviours),
            "rule": self.rule.to_json(),
            "untuned": self.untuned.to_json(),
            "tuning_score": self.tuning_score,
            "untuned_tuning_score": self.untuned_tuning_score,
            "incumbents": [
                r.to_json() | {"tuning_score": score}
                for r, score in zip(INCUMBENTS, self.incumbent_scores, strict=True)
            ],
            "search_score": self.search_score,
            "measure": "I",
            "scored": self.scored,
            "search_episodes": self.search_episodes,
            "confirm_episodes": self.confirm_episodes,
            "finalists": self.finalists,
            "tuning_robot_steps": self.robot_steps,
            "ga_run_robot_steps": self.ga_run_robot_steps,
            "tuning_share_of_ga_run": self.robot_steps / self.ga_run_robot_steps,
        }


def _scores(spec: ExperimentSpec, rules: list[FamilyRule], seeds: list[int]) -> np.ndarray:
    from core.evaluation.organiser import genome_layout  # late: core.evaluation imports spec
    from core.study.validation import validate

    layout = genome_layout(spec.organiser)
    genes = np.stack([family_chromosome(layout, r) for r in rules])
    return np.asarray(validate(spec, genes, seeds).measure_i, dtype=np.float64)


def tune_family(job: BaselineSearchJob, study_seed: int = STUDY_SEED) -> BaselineSearchResult:
    """The re-tuned rule of `job`'s combination (see the module docstring)."""
    b = job.budget
    rng = rng_for(study_seed, f"baseline search {job.code}")
    search_seeds = tuning_seeds(b.search_episodes, SEARCH_EPISODE_OFFSET)
    confirm_seeds = tuning_seeds(b.confirm_episodes, SEARCH_EPISODE_OFFSET + b.search_episodes)
    n, d = len(INCUMBENTS), len(SEARCH_BOX)
    drawn = rng.random((b.random_candidates, d))
    points = [*(to_unit(r) for r in INCUMBENTS), *drawn]
    rules = [*INCUMBENTS, *(from_unit(u) for u in drawn)]
    scores = list(_scores(job.spec, rules, search_seeds))
    best = int(np.argmax(scores))  # the earliest on a tie: the first-edition rule first
    sigma = INITIAL_SIGMA
    for _ in range(b.refine_rounds):
        batch = np.clip(points[best] + sigma * rng.standard_normal((b.refine_batch, d)), 0, 1)
        batch_rules = [from_unit(u) for u in batch]
        batch_scores = _scores(job.spec, batch_rules, search_seeds)
        k = int(np.argmax(batch_scores))
        if batch_scores[k] > scores[best]:
            best = len(scores) + k
        else:
            sigma /= 2
        points += list(batch)
        rules += batch_rules
        scores += list(batch_scores)

    order = np.argsort(-np.asarray(scores), kind="stable")
    # The incumbents are finalists whatever their search scores, then the best others.
    finalists = [*range(n), *(int(i) for i in order if i >= n)][: b.finalists + n]
    confirm = _scores(job.spec, [rules[i] for i in finalists], confirm_seeds)
    chosen = int(np.argmax(confirm))  # ties: the first-edition rule (finalist 0)
    ev = job.spec.evaluation
    robot_steps = (len(rules) * b.search_episodes + len(finalists) * b.confirm_episodes) * (
        ev.copies * ev.steps
    )
    return BaselineSearchResult(
        code=job.code,
        behaviours=job.behaviours,
        rule=rules[finalists[chosen]],
        untuned=INCUMBENTS[0],
        tuning_score=float(confirm[chosen]),
        untuned_tuning_score=float(confirm[0]),
        incumbent_scores=tuple(float(x) for x in confirm[:n]),
        search_score=float(scores[finalists[chosen]]),
        scored=len(rules),
        search_episodes=b.search_episodes,
        confirm_episodes=b.confirm_episodes,
        finalists=len(finalists),
        robot_steps=robot_steps,
        ga_run_robot_steps=job.ga_run_robot_steps,
    )


def baselines_section(budget: Budget, results: list[BaselineSearchResult]) -> dict[str, Any]:
    """data.json `baselines`: the method, its budget, and the re-tuned rule per combination."""
    return {
        "family": "core/study/rule_family.py FamilyRule (the first-edition rule a member)",
        "method": "seeded random search, local refinement, confirmation on fresh tuning "
        "environments (core/study/baseline_search.py)",
        "measure": "I",
        "environments": "tuning",
        "budget": asdict(budget.baseline_search) if budget.baseline_search else None,
        "search_box": [asdict(p) for p in SEARCH_BOX],
        "tuning_robot_steps": sum(r.robot_steps for r in results),
        "combinations": {r.code: r.describe() for r in results},
    }
