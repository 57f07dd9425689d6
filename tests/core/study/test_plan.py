"""The study plan: what `umevo study paper` runs at each budget."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from core.study.plan import (
    BUDGETS,
    FIRST_EDITION_BUDGETS,
    QUARTET,
    SCALING_SETS,
    budget_for,
    first_edition_model,
    generality_combinations,
    make_spec,
    merged,
    nested,
    scaling_configs,
    seeded_plan,
    seeding_supported,
    study_plan,
)

COMMITTED = Path(__file__).resolve().parents[3] / "docs" / "results" / "edition-1"


def test_generality_lists_the_16_distinct_version_combinations_in_behaviour_order() -> None:
    combos = generality_combinations()
    assert len(set(combos)) == 16
    for combo in combos:
        assert [code[:2] for code in combo] == ["B1", "B2", "B3", "B4"]
        assert all(code[3] in "12" for code in combo)


def test_first_edition_full_budget_is_table_i_with_five_basic_seeds_per_measure() -> None:
    runs = study_plan(budget_for("full", 1))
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


@pytest.mark.parametrize("name", ["reduced", "full"])
def test_first_edition_budgets_are_those_its_committed_reports_were_made_with(name: str) -> None:
    path = COMMITTED / name / "data.json"
    committed = json.loads(path.read_text())
    assert committed["budget"].get("edition", 1) == 1, f"{path} is not the first edition's"
    assert FIRST_EDITION_BUDGETS[name].describe() == committed["budget"]
    planned = {r.key for r in study_plan(budget_for(name, 1))}
    assert planned == set(committed["runs"])


def test_first_edition_runs_are_the_first_edition_model_whatever_the_search() -> None:
    budget = budget_for("reduced", 1)
    for run in study_plan(budget, search={"ga.init_range": 3.0}):
        plain = make_spec(
            budget, run.spec.name, run.behaviours, run.spec.ga.generations, run.seed,
            run.measure, run.degree, first_edition_model(),
        )  # fmt: skip
        assert run.spec == plain


def test_second_edition_has_ten_basic_seeds_per_measure_and_five_per_combination_and_scaling() -> (
    None
):
    runs = study_plan(BUDGETS["full"])
    per_config: dict[str, int] = {}
    for run in runs:
        per_config[run.config] = per_config.get(run.config, 0) + 1
    assert per_config["basic/I"] == per_config["basic/II"] == 10
    assert all(n >= 5 for c, n in per_config.items() if not c.startswith("basic/"))
    assert len([c for c in per_config if c.startswith("generality/")]) == 16
    reduced = {r.config: 0 for r in study_plan(BUDGETS["reduced"])}
    for run in study_plan(BUDGETS["reduced"]):
        reduced[run.config] += 1
    assert reduced["basic/I"] == 3 and reduced["generality/1111"] == 2
    for budget in BUDGETS.values():  # every part of the study runs at both budgets
        assert budget.edition == 2 and budget.tuning is not None
        assert budget.selection_candidates > 1 and budget.selection_episodes > 0
        assert budget.baseline_tuning_episodes > 0 and budget.seeded_seeds
        assert budget.reach_every > 0


def test_second_edition_runs_take_the_search_options_the_tuning_study_chose() -> None:
    runs = study_plan(BUDGETS["reduced"], search={"ga.init_range": 3.0, "ga.mutation_rate": 0.02})
    assert {(r.spec.ga.init_range, r.spec.ga.mutation_rate) for r in runs} == {(3.0, 0.02)}
    default = study_plan(BUDGETS["reduced"])
    assert {r.spec.ga.init_range for r in default} == {1.0}


def test_overrides_nest_dotted_names_and_merge_leaf_by_leaf() -> None:
    assert nested({"ga.init_range": 3.0, "organiser.degree": 1}) == {
        "ga": {"init_range": 3.0},
        "organiser": {"degree": 1},
    }
    assert merged({"ga": {"a": 1, "b": 2}, "x": 1}, {"ga": {"b": 3}}) == {
        "ga": {"a": 1, "b": 3},
        "x": 1,
    }


def test_an_unknown_edition_is_refused_naming_the_choices() -> None:
    with pytest.raises(ValueError, match=r"edition=4.*1, 2 or 3"):
        budget_for("reduced", 4)  # type: ignore[arg-type]


def test_seeded_runs_put_the_given_chromosome_in_generation_0_where_the_ga_can_be_seeded() -> None:
    budget = BUDGETS["reduced"]
    layout_genes = study_plan(budget)[0].spec
    from core.evaluation.organiser import genome_layout
    from core.study.baselines import hand_coded_chromosome

    hand = hand_coded_chromosome(genome_layout(layout_genes.organiser))
    runs = seeded_plan(budget, hand)
    if not seeding_supported():
        assert runs == []  # the GA has no ga.initial_chromosomes: nothing can be seeded
        pytest.skip("ga.initial_chromosomes is not a spec field yet; the seeded runs are skipped")
    assert [r.seed for r in runs] == list(budget.seeded_seeds)
    for run in runs:
        seeded = getattr(run.spec.ga, "initial_chromosomes")  # noqa: B009 (a field hB adds)
        assert [list(c) for c in seeded] == [list(hand)]
        assert run.behaviours == QUARTET and run.measure == "I"
