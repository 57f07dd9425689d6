"""The third edition's plan: the GA-vs-CMA-ES runs are paired by seed at equal evaluations, on
seeds of their own, and `umevo study spec` prints the seeded runs with the re-tuned family
member the committed report recorded."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from core.evaluation.organiser import genome_layout
from core.study.budgets import budget_for
from core.study.rule_family import FamilyRule, family_chromosome
from core.study.runs import every_run
from core.study.search_comparison import search_comparison_plan
from server.study.run_specs import study_run_spec

REPORT = Path(__file__).resolve().parents[2] / "docs" / "results" / "reduced"


def test_ga_and_cma_es_runs_pair_by_seed_at_equal_evaluations_on_seeds_of_their_own() -> None:
    budget = budget_for("full", 3)
    runs = search_comparison_plan(budget)
    assert budget.search_comparison is not None
    ga = {r.seed: r for r in runs if r.spec.search.algorithm == "ga"}
    cma = {r.seed: r for r in runs if r.spec.search.algorithm == "cma-es"}
    assert set(ga) == set(cma) == set(budget.search_comparison.seeds)
    for seed, run in ga.items():
        assert run.spec.ga.generations == cma[seed].spec.ga.generations == 1000
        assert run.spec.robot_steps() == cma[seed].spec.robot_steps()
    others = {r.seed for r in every_run(budget, None, None) if r.group != "search"}
    assert not others & set(ga)


def test_study_spec_of_a_seeded_run_starts_from_the_recorded_quartet_rule() -> None:
    data = json.loads((REPORT / "data.json").read_text())
    rule = FamilyRule(**data["baselines"]["combinations"]["1111"]["rule"])
    budget = budget_for("reduced", 3)
    text = study_run_spec(budget, "seeded/I/seed-201", REPORT, "umevo study spec")
    spec = yaml.safe_load(text)
    seeded = np.array(spec["ga"]["initial_chromosomes"][0])
    search = data["tuning"]["chosen_overrides"]  # the encoding the tuning study chose
    run = next(r for r in every_run(budget, search, None) if r.key == "basic/I/seed-1")
    expected = family_chromosome(genome_layout(run.spec.organiser), rule)
    assert np.array_equal(seeded, expected)


def test_analysis_steps_plug_in_by_key_and_the_missing_ones_are_listed_as_pending() -> None:
    from server.study.third_edition import StepContext, run_steps

    budget = budget_for("reduced", 3)
    context = StepContext(budget, {}, {}, {"deaths": {"episodes": 12}})
    assert run_steps(context, {}) == {"pending_steps": ["oracle"]}
    plugged = run_steps(context, {"oracle": lambda c: {"arms": {}}, "later": lambda c: None})
    assert plugged == {"oracle": {"arms": {}}, "pending_steps": []}


def test_the_full_budget_makes_every_key_issue_23_names_at_the_sizes_it_names() -> None:
    # Without running it: each data.json key's producer is switched on at the full budget,
    # at the sizes the issue asks for (the reduced report shows each producer's output).
    from dataclasses import replace

    from core.study.power import generality_design
    from server.study.oracle import oracle_step
    from server.study.third_edition import STEPS, StepContext, run_steps

    budget = budget_for("full", 3)
    described = budget.describe()
    assert len(described["generality_seeds"]) >= 10
    assert described["validation_episodes"] >= 50
    assert generality_design(budget).can_decide  # Holm over 16 can reach 0.05
    assert budget.baseline_search is not None  # `baselines`
    comparison = budget.search_comparison  # `search_comparison`
    assert comparison is not None and len(comparison.seeds) >= 10
    assert comparison.generations == 1000 and comparison.score_every == 50
    assert budget.deaths_episodes >= 50  # `deaths`
    assert budget.oracle_episodes >= 50 and STEPS["oracle"] is oracle_step  # `oracle`
    assert described["oracle_episodes"] == budget.oracle_episodes
    # a budget without oracle episodes leaves `oracle` pending instead of faking it
    off = StepContext(replace(budget, oracle_episodes=0), {}, {}, {"deaths": {}})
    assert oracle_step(off) is None
    assert run_steps(off)["pending_steps"] == ["oracle"]
