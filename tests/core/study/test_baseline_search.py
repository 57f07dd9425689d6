"""Re-tuning the hand-coded family: stronger only, deterministic, on tuning environments, costed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.study.baseline_search import (
    INCUMBENTS,
    SEARCH_EPISODE_OFFSET,
    BaselineSearchJob,
    BaselineSearchResult,
    baseline_search_plan,
    baselines_section,
    tune_family,
)
from core.study.baselines import hand_coded_chromosome
from core.study.budgets import BaselineSearchBudget, budget_for
from core.study.environments import selection_seeds, tuning_seeds, validation_seeds
from core.study.plan import QUARTET, generality_combinations, make_spec
from core.study.validation import validate

TINY = BaselineSearchBudget(
    random_candidates=5, refine_rounds=2, refine_batch=3, search_episodes=2, finalists=2,
    confirm_episodes=3,
)  # fmt: skip


@pytest.fixture(scope="module")
def job() -> BaselineSearchJob:
    budget = replace(budget_for("reduced", 3), steps=250, copies=2)
    spec = make_spec(budget, "tiny", ("B1.1", "B2.2", "B3.1", "B4.2"), 3, 1)
    return BaselineSearchJob("1212", spec.organiser.behaviours, spec, TINY, 10**6)


@pytest.fixture(scope="module")
def result(job: BaselineSearchJob) -> BaselineSearchResult:
    return tune_family(job)


def test_the_retuned_rule_scores_at_least_the_first_edition_rule_on_its_tuning_episodes(
    result: BaselineSearchResult,
) -> None:
    assert result.tuning_score >= result.untuned_tuning_score
    assert result.untuned_tuning_score == result.incumbent_scores[0]
    assert result.tuning_score >= max(result.incumbent_scores)  # the second edition's rule too


def test_the_untuned_score_is_the_first_edition_chromosome_on_the_confirmation_episodes(
    job: BaselineSearchJob, result: BaselineSearchResult
) -> None:
    seeds = tuning_seeds(TINY.confirm_episodes, SEARCH_EPISODE_OFFSET + TINY.search_episodes)
    genes = hand_coded_chromosome(genome_layout(job.spec.organiser))
    assert validate(job.spec, genes, seeds).measure_i[0] == result.untuned_tuning_score


def test_the_family_search_is_a_pure_function_of_its_job(
    job: BaselineSearchJob, result: BaselineSearchResult
) -> None:
    again = tune_family(job)
    assert again == result
    other = tune_family(job, study_seed=7)
    assert other.rule != result.rule  # the draws follow the study seed


def test_the_family_search_counts_every_scored_episode_in_robot_steps(
    job: BaselineSearchJob, result: BaselineSearchResult
) -> None:
    n = len(INCUMBENTS)
    scored = n + TINY.random_candidates + TINY.refine_rounds * TINY.refine_batch
    episodes = scored * TINY.search_episodes + (TINY.finalists + n) * TINY.confirm_episodes
    assert result.scored == scored and result.finalists == TINY.finalists + n
    assert result.robot_steps == episodes * 2 * 250 == job.planned_robot_steps
    row = result.describe()
    assert row["tuning_robot_steps"] == result.robot_steps
    assert row["tuning_share_of_ga_run"] == result.robot_steps / 10**6
    assert set(row["rule"]) == set(row["untuned"])


def test_the_family_search_meets_only_tuning_environments() -> None:
    budget = budget_for("full", 3).baseline_search
    assert budget is not None
    episodes = budget.search_episodes + budget.confirm_episodes
    used = set(tuning_seeds(episodes, SEARCH_EPISODE_OFFSET))
    assert len(used) == episodes
    assert not used & set(validation_seeds(200)) and not used & set(selection_seeds(200))


@pytest.mark.parametrize("name", ["reduced", "full"])
def test_third_edition_family_search_costs_at_least_a_tenth_of_a_basic_ga_run(name: str) -> None:
    budget = budget_for(name, 3)  # type: ignore[arg-type]
    jobs = baseline_search_plan(budget)
    assert [j.behaviours for j in jobs] == generality_combinations()
    basic = make_spec(budget, "b", QUARTET, budget.basic_generations, 1).robot_steps()
    for j in jobs:
        assert j.ga_run_robot_steps == basic
        assert j.planned_robot_steps >= 0.1 * basic
        assert j.planned_robot_steps >= 0.1 * j.spec.robot_steps()  # its own GA runs too


def test_earlier_editions_plan_no_family_search() -> None:
    assert baseline_search_plan(budget_for("full", 2)) == []
    assert baseline_search_plan(budget_for("full", 1)) == []


def test_baselines_section_lists_each_combination_with_its_budget(
    result: BaselineSearchResult,
) -> None:
    section = baselines_section(budget_for("reduced", 3), [result])
    assert section["combinations"]["1212"]["tuning_score"] == result.tuning_score
    assert section["tuning_robot_steps"] == result.robot_steps
    assert section["budget"]["finalists"] == 4
    assert len(section["combinations"]["1212"]["incumbents"]) == len(INCUMBENTS)
    assert np.isfinite(section["combinations"]["1212"]["search_score"])
