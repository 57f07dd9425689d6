"""The study plan: what `umevo study paper` runs at each budget."""

from __future__ import annotations

from core.study.plan import (
    BUDGETS,
    QUARTET,
    SCALING_SETS,
    generality_combinations,
    scaling_configs,
    study_plan,
)


def test_generality_lists_the_16_distinct_version_combinations_in_behaviour_order() -> None:
    combos = generality_combinations()
    assert len(set(combos)) == 16
    for combo in combos:
        assert [code[:2] for code in combo] == ["B1", "B2", "B3", "B4"]
        assert all(code[3] in "12" for code in combo)


def test_full_budget_is_table_i_with_five_basic_seeds_for_each_fitness_measure() -> None:
    runs = study_plan(BUDGETS["full"])
    basic = [r for r in runs if r.group == "basic"]
    assert {(r.measure, r.seed) for r in basic} == {
        (m, s) for m in ("I", "II") for s in range(1, 6)
    }
    for run in basic:
        spec = run.spec
        assert (spec.ga.population_size, spec.ga.generations) == (100, 500)
        assert (spec.evaluation.copies, spec.evaluation.steps, spec.evaluation.dt_s) == (
            5,
            2000,
            0.02,
        )
        assert spec.organiser.behaviours == QUARTET
        assert spec.evaluation.fitness_measure == {"I": "sum", "II": "min"}[run.measure]
    generality = [r for r in runs if r.group == "generality"]
    assert {r.spec.ga.generations for r in generality} == {200}
    assert len({r.behaviours for r in generality}) == 16


def test_scaling_covers_4_6_8_behaviours_and_degrees_1_2_3_reusing_the_quartet_runs() -> None:
    runs = {r.config for r in study_plan(BUDGETS["reduced"])}
    rows = scaling_configs()
    assert {(n, p) for _, _, n, p in rows} == {(4, 2), (6, 2), (8, 2), (4, 1), (4, 3)}
    assert all(config in runs for _, config, _, _ in rows)
    assert len(SCALING_SETS[8]) == 8


def test_idempotency_key_is_stable_and_changes_with_the_spec() -> None:
    first = study_plan(BUDGETS["reduced"])
    again = study_plan(BUDGETS["reduced"])
    assert [r.idempotency_key() for r in first] == [r.idempotency_key() for r in again]
    full = {r.key: r.idempotency_key() for r in study_plan(BUDGETS["full"])}
    assert all(full[r.key] != r.idempotency_key() for r in first if r.key in full)
    assert len({r.key for r in first}) == len(first)
