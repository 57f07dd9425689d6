"""Every run of the paper study for given choices, in the order `umevo study paper` submits
them: the tuning runs (second edition), the plan's runs, the GA seeded with the hand-coded
organiser (second edition). The pipeline (server/study/pipeline.py) submits exactly these;
`umevo study spec` prints one of them, the choices read from the study's report.

The choices are what the second edition learns before its main runs: `search`, the GA
options its tuning study chose, and `rule`, the hand-coded rule re-tuned on tuning
environments (the seeded runs start from its chromosome). The third edition's `rule` is the
hand-coded family's member re-tuned for the quartet (`core.study.baseline_search`, data.json
`baselines.combinations.1111.rule`), and its study adds the GA-vs-CMA-ES runs
(`core.study.search_comparison`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from core.evaluation.organiser import genome_layout
from core.study.baselines import HandCodedRule, hand_coded_chromosome
from core.study.budgets import Budget
from core.study.plan import StudyRun, seeded_plan, study_plan
from core.study.rule_family import FamilyRule, family_chromosome
from core.study.search_comparison import search_comparison_plan
from core.study.tuning import GRIDS, SearchSetting, available, tuning_plan


def tuning_settings(budget: Budget) -> tuple[list[SearchSetting], list[dict[str, Any]]]:
    """The tuning study's settings that this spec model has, and the ones it skips."""
    if budget.tuning is None or budget.edition == 1:
        return [], []
    return available(GRIDS[budget.tuning.grid])


Rule = HandCodedRule | FamilyRule


def seeded_runs(
    budget: Budget,
    runs: list[StudyRun],
    rule: Rule | None,
    search: Mapping[str, Any] | None,
) -> list[StudyRun]:
    """The runs seeded with the hand-coded organiser of `rule` (second and third editions;
    the third edition's rule is a `FamilyRule`, the first-edition rule where none is given)."""
    if budget.edition == 1:
        return []
    layout = genome_layout(runs[0].spec.organiser)
    if isinstance(rule, FamilyRule):
        return seeded_plan(budget, family_chromosome(layout, rule), search)
    return seeded_plan(budget, hand_coded_chromosome(layout, rule), search)


def every_run(
    budget: Budget, search: Mapping[str, Any] | None, rule: Rule | None
) -> list[StudyRun]:
    """The whole study's runs with these choices, tuning runs first, the GA-vs-CMA-ES runs
    (third edition) last."""
    settings, _ = tuning_settings(budget)
    runs = study_plan(budget, search)
    return [
        *tuning_plan(budget, settings),
        *runs,
        *seeded_runs(budget, runs, rule, search),
        *search_comparison_plan(budget, search),
    ]
