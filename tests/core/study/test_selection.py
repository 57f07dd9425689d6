"""Selection of the reported organiser on selection environments (the winner's curse)."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.study.baselines import hand_coded_chromosome, random_chromosomes
from core.study.environments import selection_seeds
from core.study.plan import BUDGETS, QUARTET, make_spec
from core.study.selection import Candidate, distinct, measure_scores, ranked_rows, select
from core.study.validation import validate

SPEC = make_spec(BUDGETS["reduced"], "t", QUARTET, generations=2, seed=1)


def test_selection_reports_the_candidate_that_scores_best_on_the_selection_episodes() -> None:
    layout = genome_layout(SPEC.organiser)
    genes = np.vstack(
        [random_chromosomes(layout, SPEC.ga, 3, seed=5), hand_coded_chromosome(layout)]
    )
    candidates = [Candidate(9, k, 100.0 - k) for k in range(4)]  # training order: random first
    seeds = selection_seeds(2)
    selection = select(SPEC, genes, candidates, seeds)
    expected = validate(SPEC, genes, seeds).measure_i
    assert np.array_equal(selection.scores, expected)
    assert selection.chosen == int(np.argmax(expected)) == 3  # the hand-coded rule wins
    described = selection.describe()
    assert described["k"] == 4 and described["chosen_index"] == 3
    assert not described["chosen_is_stored_best"]
    assert [c["selection_score"] for c in described["candidates"]] == list(expected)


def test_selection_keeps_the_stored_best_on_a_tie_and_scores_measure_ii_runs_by_their_minimum() -> (
    None
):
    layout = genome_layout(SPEC.organiser)
    hand = hand_coded_chromosome(layout)
    twice = np.stack([hand, hand])
    selection = select(
        SPEC, twice, [Candidate(3, 0, 1.0), Candidate(4, 0, 2.0)], selection_seeds(1)
    )
    assert selection.chosen == 0
    spec_ii = make_spec(BUDGETS["reduced"], "t", QUARTET, generations=2, seed=1, measure="II")
    v = validate(spec_ii, hand[None], selection_seeds(2))
    assert measure_scores(spec_ii, hand[None], selection_seeds(2))[0] == pytest.approx(
        v.measure_ii[0]
    )


def test_candidates_are_ranked_fittest_first_and_repeated_elites_count_once() -> None:
    rows = [(3, 0, 1.0), (4, 1, 2.0), (4, 0, 1.0), (5, 2, None), (2, 7, float("nan"))]
    assert ranked_rows(rows) == [(4, 1, 2.0), (4, 0, 1.0), (3, 0, 1.0)]
    a, b = np.zeros(3), np.ones(3)
    assert distinct([a, b, a.copy(), b]) == [0, 1]


def test_select_refuses_a_candidate_list_that_does_not_match_the_chromosomes() -> None:
    with pytest.raises(ValueError, match="candidates"):
        select(SPEC, np.zeros((2, 5)), [Candidate(0, 0, 1.0)], selection_seeds(1))
