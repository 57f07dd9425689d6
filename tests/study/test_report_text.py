"""The report's words follow its tests: a synthetic study whose evolved organisers clearly win,
clearly lose or tie says exactly that, with the p-values, and no sentence claims a difference
whose test failed."""

from __future__ import annotations

import itertools

import pytest

from core.study.statistics import holm
from server.study.report import render_markdown
from server.study.significance import study_statistics
from server.study.verdicts import p_text, verdict
from tests.study.synthetic import committed_data, synthetic_data, with_second_edition

WIN = "Evolved organisers of the basic quartet beat the hand-coded organiser on validation"
LOSE = "Evolved organisers of the basic quartet lose to the hand-coded organiser on validation"
TIE = (
    "there is no detectable difference between the evolved organisers of the basic quartet "
    "and the hand-coded organiser"
)


def conclusion(markdown: str) -> str:
    return markdown.split("## Conclusion\n", 1)[1]


def basic_test(data: dict, against: str) -> dict:
    family = study_statistics(data)["families"]["basic"]
    return next(r for r in family if r["config"] == "basic/I" and r["against"] == against)


def test_clear_win_is_written_as_a_win_with_its_test() -> None:
    data = synthetic_data([20.0 + 0.1 * k for k in range(10)], hand_i=10.0)
    text = conclusion(render_markdown(data))
    record = basic_test(data, "hand-coded")
    # All 10 seeds above: exact two-sided p = 2 / 2^10; Holm over the table's 4 tests.
    assert record["p"] == pytest.approx(2 / 2**10)
    family = study_statistics(data)["families"]["basic"]
    assert record["p_holm"] == pytest.approx(holm([r["p"] for r in family])[0])
    assert WIN in text
    assert f"W+ = 55, n = 10, {p_text(record['p'])}, Holm {p_text(record['p_holm'])}" in text
    assert LOSE not in text and TIE not in text.lower()


def test_clear_loss_is_written_as_a_loss_with_its_test() -> None:
    data = synthetic_data([1.0 + 0.1 * k for k in range(10)], hand_i=10.0)
    text = conclusion(render_markdown(data))
    record = basic_test(data, "hand-coded")
    assert record["p"] == pytest.approx(2 / 2**10) and record["effect"] == -1.0
    assert LOSE in text
    assert f"W+ = 0, n = 10, {p_text(record['p'])}, Holm {p_text(record['p_holm'])}" in text
    assert WIN not in text


def test_a_tie_is_written_as_no_detectable_difference() -> None:
    data = synthetic_data([10.0 + d for d in (-1.5, 1.4, -0.3, 0.2, 0.9, -0.8)], hand_i=10.0)
    text = conclusion(render_markdown(data))
    record = basic_test(data, "hand-coded")
    assert record["p"] > 0.5
    assert TIE in text.lower()
    assert p_text(record["p"]) in text
    assert WIN not in text and LOSE not in text


def test_a_win_too_small_for_its_test_is_not_written() -> None:
    # Every seed above the hand-coded organiser, but three seeds cannot reach p < 0.05.
    data = synthetic_data([20.0, 21.0, 22.0], hand_i=10.0)
    text = render_markdown(data)
    assert basic_test(data, "hand-coded")["p"] == pytest.approx(0.25)
    assert WIN not in text
    assert TIE in conclusion(text).lower()
    assert "no test could have reached p < 0.05" in text


def test_generality_counts_are_the_tests_outcomes() -> None:
    data = synthetic_data([20.0 + k for k in range(10)], 10.0, [20.0 + k for k in range(10)])
    results = render_markdown(data).split("## Results\n", 1)[1]
    assert "score higher in 16, lower in 0 and show no detectable difference in 0 of the 16" in (
        results
    )
    # 16 exact p = 2^-9 each: Holm multiplies the smallest by 16 and keeps them all below 0.05.
    family = study_statistics(data)["families"]["generality"]
    assert all(r["p_holm"] == pytest.approx(16 * 2**-9) for r in family)


def test_the_committed_reports_render_without_claims_their_tests_reject() -> None:
    text = render_markdown(committed_data())
    assert "beats hand-coded" not in text and "support the paper's claim" not in text
    assert "worked in" not in text and "generations to the threshold" not in text
    assert "no detectable difference" in text


@pytest.mark.parametrize(
    ("p_holm", "effect"),
    list(itertools.product((0.0001, 0.049, 0.05, 0.3, 1.0), (-1, -0.2, 0.2, 1))),
)
def test_a_sentence_claims_a_difference_only_when_its_test_found_one(
    p_holm: float, effect: float
) -> None:
    record = {
        "test": "Mann-Whitney U",
        "statistic": 3.0,
        "p": p_holm / 2,
        "p_holm": p_holm,
        "n_a": 10,
        "n_b": 10,
        "effect_name": "Cliff's delta",
        "effect": effect,
        "value": "measure_i",
        "difference": {"estimate": effect, "low": effect - 1, "high": effect + 1},
    }
    text = verdict(record, "A", "B", "validation I")
    assert f"Holm {p_text(p_holm)}" in text
    if p_holm >= 0.05:
        assert text.startswith("no detectable difference") and "score" not in text
    else:
        assert text.startswith("A score higher" if effect > 0 else "A score lower")


def test_second_edition_sections_render_with_their_tests() -> None:
    data = synthetic_data([20.0 + 0.1 * k for k in range(10)], hand_i=10.0)
    tuning = {
        "first-edition": [1.0, 1.1, 1.2, 1.3, 1.4],
        "gaussian": [5.0, 5.1, 5.2, 5.3, 5.4],  # fully separated: exact p = 2 / C(10, 5)
        "init-3": [1.05, 1.15, 1.25, 1.35, 1.45],
    }
    data = with_second_edition(data, tuning, seeded_i=[12.0 + 0.1 * k for k in range(10)])
    text = render_markdown(data)
    for title in ("Tuning study", "re-tuned hand-coded", "Which organiser a run reports",
                  "reach the designer", "seeded with the hand-coded"):  # fmt: skip
        assert title in text
    family = {r["config"]: r for r in study_statistics(data)["families"]["tuning"]}
    assert family["gaussian"]["p"] == pytest.approx(2 / 252)
    assert "The tuning study chose `gaussian`; runs with `gaussian` score higher" in text
    assert "init-3" in text and family["init-3"]["outcome"] == "no detectable difference"
    # Seeded runs all above their hand-coded organiser (10 m): exact p = 2 / 2^10.
    seeded = study_statistics(data)["families"]["seeded"][0]
    assert seeded["p"] == pytest.approx(2 / 2**10)
    assert "Seeded with the hand-coded organiser, the GA improves on it" in text


def test_second_edition_sections_are_skipped_when_absent() -> None:
    text = render_markdown(committed_data())
    assert "Tuning study" not in text and "seeded with the hand-coded" not in text.lower()


def test_the_winners_curse_summary_is_reported() -> None:
    data = with_second_edition(committed_data(), {"first-edition": [1.0, 2.0]}, seeded_i=[3.0])
    data["selection"] |= {
        "runs_selected": 4,
        "runs_reporting_another_than_the_stored_best": 3,
        "mean_validation_gain_over_stored_best": 0.25,
        "median_validation_over_training_of_stored_best": 0.66,
        "median_validation_over_selection_score_of_reported": 0.9,
    }
    text = render_markdown(data)
    assert "Of 4 runs, 3 report another organiser than their stored best" in text
    assert "0.25 m more on average" in text and "median 0.66 of its training" in text


def test_terms_of_a_scaled_run_say_what_each_variable_stands_for() -> None:
    data = committed_data()
    data["analysis"].pop("scaled_variables", None)
    assert "stands for" not in render_markdown(data)  # raw variables: nothing to explain
    data["analysis"]["scaled_variables"] = {"S0": "16·S0", "E": "4·E - 3"}
    text = render_markdown(data)
    assert "so in the terms above S0 stands for 16·S0 and E for 4·E - 3." in text


def test_a_tie_with_the_designer_says_whether_the_search_reaches_and_keeps_its_level() -> None:
    tie = [10.0 + d for d in (-1.5, 1.4, -0.3, 0.2, 0.9, -0.8)]
    data = with_second_edition(synthetic_data(tie, hand_i=10.0), {"first-edition": [1.0]}, tie)
    data["reach"] |= {"reached": 5, "of": 6, "median_generations_to_reach": 40.0}
    plateau = conclusion(render_markdown(data))
    assert "5 of 6 runs from random reached" in plateau and "(median generation 40)" in plateau
    assert "ends with no detectable difference from it" in plateau
    assert "plateau" not in plateau  # a tie and a search that reaches it show no plateau
    data["reach"] |= {"reached": 1, "of": 6}
    unreached = conclusion(render_markdown(data))
    assert "does not reliably reach the designer's level" in unreached
    assert "plateau" not in unreached


def test_a_win_over_the_designer_needs_no_explanation_of_why_not() -> None:
    data = synthetic_data([20.0 + 0.1 * k for k in range(10)], hand_i=10.0)
    data = with_second_edition(data, {"first-edition": [1.0]}, seeded_i=[10.0] * 10)
    text = conclusion(render_markdown(data))
    assert WIN in text and "Why not" not in text and "plateau" not in text
