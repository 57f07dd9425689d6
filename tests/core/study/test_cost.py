"""The study's cost in robot-steps, from its plan."""

from __future__ import annotations

from core.study.cost import ROBOT_STEPS_PER_CORE_S, study_cost
from core.study.plan import BUDGETS, budget_for, study_plan
from core.study.tuning import GRIDS, available, tuning_plan


def test_evolution_costs_population_times_generations_times_copies_times_steps_per_run() -> None:
    budget = BUDGETS["full"]
    cost = study_cost(budget, study_plan(budget))
    # Table I: N = 100, N_e = 5, T = 2000; 2 measures x 10 seeds x 500 generations for the basic
    # runs, (16 combinations + 4 scaling runs) x 5 seeds x 200 generations for the others.
    per_generation = 100 * 5 * 2000
    expected = per_generation * (2 * 10 * 500 + (16 + 4) * 5 * 200)
    assert cost["robot_steps"]["evolution"] == expected == 30_000_000_000
    assert cost["total_robot_steps"] == sum(cost["robot_steps"].values())
    hours = cost["total_robot_steps"] / (ROBOT_STEPS_PER_CORE_S * 2) / 3600
    assert cost["estimated_hours"] == round(hours, 2)


def test_every_second_edition_part_has_a_cost_and_the_first_edition_has_none_of_them() -> None:
    budget = BUDGETS["reduced"]
    assert budget.tuning is not None
    tuning = tuning_plan(budget, available(GRIDS[budget.tuning.grid])[0])
    parts = study_cost(budget, study_plan(budget), tuning)["robot_steps"]
    for part in ("selection", "tuning_evolution", "tuning_scoring", "baseline_tuning", "reach"):
        assert parts[part] > 0, part
    first = budget_for("reduced", 1)
    parts_1 = study_cost(first, study_plan(first))["robot_steps"]
    assert parts_1["selection"] == parts_1["tuning_evolution"] == parts_1["reach"] == 0
    assert parts_1["evolution"] == 68_400_000  # the first edition's reduced study, as committed


def test_third_edition_cost_counts_the_family_search_per_combination() -> None:
    from core.study.baseline_search import baseline_search_plan

    budget = budget_for("full", 3)
    cost = study_cost(budget, study_plan(budget))
    jobs = baseline_search_plan(budget)
    assert cost["robot_steps"]["baseline_search"] == sum(j.planned_robot_steps for j in jobs)
    assert cost["robot_steps"]["baseline_tuning"] == 0
    second = budget_for("full", 2)
    assert "baseline_search" not in study_cost(second, study_plan(second))["robot_steps"]


def test_third_edition_cost_counts_the_oracle_and_deaths_the_earlier_editions_neither() -> None:
    from core.study.cost import ORACLE_ARMS, ORACLE_LOOK_AHEAD_PER_STEP

    budget = budget_for("full", 3)
    parts = study_cost(budget, study_plan(budget))["robot_steps"]
    executed = ORACLE_ARMS * budget.oracle_episodes * 5 * 2000  # 4 arms x 50 x N_e x T
    assert parts["oracle_look_ahead"] == executed * ORACLE_LOOK_AHEAD_PER_STEP
    assert parts["oracle_validation"] > executed
    assert parts["deaths"] == 2 * (len(budget.basic_seeds) + 1) * 50 * 5 * 2000
    # the oracle is about 1 % of the main runs' evolution alone
    assert parts["oracle_look_ahead"] < 0.02 * parts["evolution"]
    for edition in (1, 2):
        earlier = budget_for("full", edition)
        others = study_cost(earlier, study_plan(earlier))["robot_steps"]
        assert not {"oracle_look_ahead", "oracle_validation", "deaths"} & set(others)
