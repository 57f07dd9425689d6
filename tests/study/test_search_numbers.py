"""The second edition's summaries of the search, from data.json-shaped rows."""

from __future__ import annotations

import pytest

from core.study.budgets import BUDGETS
from server.study.search_numbers import reach_summary, winners_curse


def _run(best: float, stored: float, chosen: float, score: float, index: int) -> dict:
    candidates = [{"selection_score": 0.0}, {"selection_score": score}]
    return {
        "best_fitness": best,
        "stored_best_validation": {"measure_i": stored},
        "validation": {"measure_i": chosen},
        "selection": {
            "measure": "sum",
            "chosen": index,
            "chosen_is_stored_best": index == 0,
            "candidates": candidates if index else [{"selection_score": score}],
        },
    }


def test_the_winners_curse_summary_compares_the_reported_organiser_with_the_stored_best() -> None:
    runs = {
        "a": _run(best=10.0, stored=6.0, chosen=8.0, score=8.0, index=1),
        "b": _run(best=10.0, stored=7.0, chosen=7.0, score=7.0, index=0),
        "c": {"selection": None},
    }
    summary = winners_curse(runs)
    assert summary["runs_selected"] == 2
    assert summary["runs_reporting_another_than_the_stored_best"] == 1
    assert summary["mean_validation_gain_over_stored_best"] == pytest.approx(1.0)
    assert summary["median_validation_over_training_of_stored_best"] == pytest.approx(0.65)
    assert summary["median_validation_over_selection_score_of_reported"] == pytest.approx(1.0)
    assert winners_curse({"c": {"selection": None}}) == {}


def test_reach_counts_the_runs_that_reach_the_hand_coded_score_and_when() -> None:
    rows = {
        "basic/I/seed-1": {"first_generation_reaching_hand_coded": 10},
        "basic/I/seed-2": {"first_generation_reaching_hand_coded": None},
        "basic/I/seed-3": {"first_generation_reaching_hand_coded": 30},
        "basic/I/seed-4": None,  # not sampled
    }
    summary = reach_summary(BUDGETS["reduced"], rows)
    assert (summary["reached"], summary["of"]) == (2, 3)
    assert summary["generations_to_reach"] == [10, 30]
    assert summary["median_generations_to_reach"] == 20.0
    assert summary["environments"].startswith("selection")


def test_a_budget_without_seeded_runs_says_so_instead_of_reporting_none() -> None:
    import numpy as np

    from server.study.search_numbers import seeded_numbers

    out = seeded_numbers(BUDGETS["reduced"], {}, np.zeros(3), {}, {}, {}, supported=True)
    assert out["ran"] is False and "seeded_seeds" in out["reason"]
    out = seeded_numbers(BUDGETS["reduced"], {}, np.zeros(3), {}, {}, {}, supported=False)
    assert out["ran"] is False and "ga.initial_chromosomes" in out["reason"]
