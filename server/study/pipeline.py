"""The paper study's phases, in order, through one client.

1. (second edition) the tuning study: short GA runs per search setting, scored on tuning
   environments; its best setting becomes the search options of every later run;
2. (second edition) the hand-coded baseline re-tuned on tuning environments;
3. the study's runs (`core.study.plan.study_plan`) and the GA seeded with the hand-coded
   organiser (`seeded_plan`), submitted together;
4. the numbers: selection of each reported organiser, validation, baselines, analysis.

The first edition runs phases 3 and 4 with its own settings only. The third edition
(server/study/third_edition.py) re-tunes the hand-coded family per combination in phase 2,
adds the GA-vs-CMA-ES runs to phase 3, and its numbers end with the analysis steps
(`third_edition.STEPS`) that the oracle and the deaths analysis plug into.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from core.evaluation.organiser import genome_layout
from core.study.baselines import RuleTuning, hand_coded_chromosome, tune_hand_coded
from core.study.budgets import Budget
from core.study.cost import study_cost
from core.study.environments import tuning_seeds
from core.study.plan import StudyRun, seeded_plan, seeding_supported, study_plan
from core.study.runs import seeded_runs, tuning_settings
from core.study.search_comparison import search_comparison_plan
from core.study.tuning import tuning_plan
from server.client import Client
from server.study import third_edition
from server.study.numbers import SearchInputs, StudyNumbers, study_numbers
from server.study.run_cache import RunCache
from server.study.runner import FetchPlan, Progress, RunResult, run_study
from server.study.search_numbers import tuning_table

#: (phase name, its runs) -> a progress callback for that phase
Phases = Callable[[str, list[StudyRun]], Progress | None]


@dataclass(frozen=True)
class StudyOutcome:
    numbers: StudyNumbers
    results: dict[str, RunResult]  # every run of the study, tuning and seeded ones included
    cost: dict[str, Any]


def fetch_plan(budget: Budget) -> Callable[[StudyRun], FetchPlan]:
    """What to read back per run: the candidates for selection; the sampled generations'
    best of the runs whose reach is measured; generation 0 of the seeded runs."""

    def plan(run: StudyRun) -> FetchPlan:
        if run.group == "search" and budget.search_comparison is not None:
            # the GA against CMA-ES: the best-so-far chromosome at every checkpoint
            every = budget.search_comparison.score_every
            return FetchPlan(candidates=0, sample_every=every, best_so_far=True)
        sampled = run.group == "seeded" or (run.group == "basic" and run.measure == "I")
        return FetchPlan(
            candidates=budget.selection_candidates,
            candidate_generations=budget.selection_generations,
            sample_every=budget.reach_every if sampled else 0,
            generation0=run.group == "seeded",
        )

    return plan


def planned_cost(budget: Budget, cores: int) -> dict[str, Any]:
    """The study's cost from its plan (the search options do not change it)."""
    settings, _ = tuning_settings(budget)
    runs = study_plan(budget)
    seeded: list[StudyRun] = []
    if budget.edition >= 2 and budget.seeded_seeds and seeding_supported():
        layout = genome_layout(runs[0].spec.organiser)
        seeded = seeded_plan(budget, hand_coded_chromosome(layout))
    comparison = search_comparison_plan(budget)
    return study_cost(budget, runs, tuning_plan(budget, settings), seeded, cores, comparison)


def run_paper_study(
    client: Client,
    budget: Budget,
    phases: Phases,
    cores: int = 2,
    cache: RunCache | None = None,
    max_running: int | None = None,
) -> StudyOutcome:
    """The whole study; with `cache`, runs completed before (on any server) are loaded from
    it, and each run completed now is written to it. `max_running`: at most this many runs
    unfinished at once (None: every run of a phase at once)."""
    fetch = fetch_plan(budget)
    settings, skipped = tuning_settings(budget)
    tuning_runs = tuning_plan(budget, settings)
    search: dict[str, Any] = {}
    tuning: dict[str, Any] | None = None
    results: dict[str, RunResult] = {}
    if tuning_runs:
        tuned = run_study(
            client, tuning_runs, phases("tuning", tuning_runs), fetch, cache, max_running
        )
        results |= tuned
        tuning, best = tuning_table(budget, tuned, settings, skipped)
        search = dict(best.overrides)
    runs = study_plan(budget, search)
    rule_tuning: RuleTuning | None = None
    if budget.edition == 2 and budget.baseline_tuning_episodes:
        rule_tuning = tune_hand_coded(runs[0].spec, tuning_seeds(budget.baseline_tuning_episodes))
    baselines = third_edition.tune_baselines(budget, search)  # [] before the third edition
    rules = third_edition.family_rules(baselines)
    seed_rule = rules.get(third_edition.QUARTET_CODE) or (rule_tuning.rule if rule_tuning else None)
    seeded = seeded_runs(budget, runs, seed_rule, search)
    comparison = search_comparison_plan(budget, search)
    everything = [*runs, *seeded, *comparison]
    main = run_study(client, everything, phases("study", everything), fetch, cache, max_running)
    results |= main
    seeded_results = {r.key: main.pop(r.key) for r in seeded}
    comparison_results = {r.key: main.pop(r.key) for r in comparison}
    inputs = SearchInputs(
        rule_tuning=rule_tuning,
        tuning=tuning,
        seeded=seeded_results,
        seeding_supported=seeding_supported(),
        family_rules=rules,
    )
    numbers = study_numbers(budget, main, inputs)
    cost = study_cost(budget, runs, tuning_runs, seeded, cores, comparison)
    if budget.edition >= 2:
        numbers.data["cost"] = cost
    if budget.edition >= 3:
        data = numbers.data
        data |= third_edition.third_edition_sections(budget, data, baselines, comparison_results)
        context = third_edition.StepContext(budget, main, rules, data, numbers.reported)
        data |= third_edition.run_steps(context)
    return StudyOutcome(numbers, results, cost)
