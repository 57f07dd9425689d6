"""The third edition's budgets: seeds of their own per group, families sized to decide."""

from __future__ import annotations

import pytest

from core.study.budgets import BUDGETS, EDITIONS, FIRST_EDITION_BUDGETS, budget_for
from core.study.environments import MAX_RUN_SEED
from core.study.plan import study_plan

THIRD_KEYS = {"baseline_search", "search_comparison", "generality_family"}


def test_third_edition_full_budget_has_ten_seeds_per_combination_and_fifty_episodes() -> None:
    b = budget_for("full", 3)
    assert b.edition == 3
    assert len(b.generality_seeds) >= 10 and b.validation_episodes >= 50
    assert b.generality_family == "per-combination"
    assert b.search_comparison is not None
    sc = b.search_comparison
    assert (len(sc.seeds), sc.generations, sc.score_every) == (10, 1000, 50)
    assert sc.selection_episodes > 0


@pytest.mark.parametrize("name", ["reduced", "full"])
def test_third_edition_groups_train_on_seeds_of_their_own(name: str) -> None:
    b = budget_for(name, 3)  # type: ignore[arg-type]
    assert b.search_comparison is not None
    groups = [b.basic_seeds, b.generality_seeds, b.seeded_seeds, b.search_comparison.seeds]
    for i, a in enumerate(groups):
        assert all(0 < s <= MAX_RUN_SEED for s in a)
        for other in groups[i + 1 :]:
            assert not set(a) & set(other)


@pytest.mark.parametrize("name", ["reduced", "full"])
def test_first_and_second_edition_budgets_describe_as_before(name: str) -> None:
    assert budget_for(name, 1) is FIRST_EDITION_BUDGETS[name]  # type: ignore[index,arg-type]
    assert budget_for(name, 2) is BUDGETS[name]  # type: ignore[index,arg-type]
    for edition in (1, 2):
        described = budget_for(name, edition).describe()  # type: ignore[arg-type]
        assert not THIRD_KEYS & set(described)
    assert set(budget_for(name, 3).describe()) >= THIRD_KEYS  # type: ignore[arg-type]


def test_the_study_command_runs_the_third_edition_on_seeds_of_its_own() -> None:
    assert EDITIONS == (1, 2, 3)
    keys = [r.key for r in study_plan(budget_for("reduced", 3))]
    assert "generality/1111/seed-101" in keys and "generality/1111/seed-1" not in keys
