"""Validation on fresh environments, and the analysis of an organiser's behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.evaluate import evaluate, replay
from core.evaluation.organiser import genome_layout
from core.rng import generation_seed
from core.study import analysis
from core.study.baselines import hand_coded_chromosome
from core.study.plan import BUDGETS, QUARTET, make_spec
from core.study.validation import validate, validation_seeds

SPEC = make_spec(BUDGETS["reduced"], "t", QUARTET, generations=2, seed=1)


def test_validation_environments_are_never_generation_environments() -> None:
    fresh = set(validation_seeds(2004, 20))
    used = {generation_seed(s, g) for s in range(1, 6) for g in range(500)}
    assert len(fresh) == 20 and not fresh & used


def test_validate_is_evaluate_per_episode_with_both_fitness_measures() -> None:
    genes = hand_coded_chromosome(genome_layout(SPEC.organiser))[None]
    seeds = validation_seeds(2004, 3)
    v = validate(SPEC, genes, seeds)
    per_episode = [evaluate(SPEC, genes, s) for s in seeds]
    assert np.array_equal(v.copy_fitness[0], np.stack([r.copy_fitness[0] for r in per_episode]))
    assert v.measure_i[0] == pytest.approx(np.mean([r.copy_fitness[0].sum() for r in per_episode]))
    assert v.measure_ii[0] == pytest.approx(np.mean([r.copy_fitness[0].min() for r in per_episode]))
    assert 0.0 <= v.survival[0] <= 1.0


def test_generations_to_threshold_band_and_mean_sd() -> None:
    assert analysis.generations_to(np.array([0.1, 0.5, 0.4, 0.9]), 0.45) == 1
    assert analysis.generations_to(np.array([0.1, 0.2]), 1.0) is None
    b = analysis.band([np.array([1.0, 2.0, 3.0]), np.array([3.0, 4.0])])
    assert np.array_equal(b.mean, [2.0, 3.0]) and np.array_equal(b.low, [1.0, 2.0])
    assert analysis.mean_sd([2.0]) == (2.0, 0.0)
    assert analysis.mean_sd([1.0, 3.0]) == pytest.approx((2.0, np.sqrt(2.0)))


def test_analysis_of_the_hand_coded_organiser_finds_its_rules() -> None:
    layout = genome_layout(SPEC.organiser)
    genes = hand_coded_chromosome(layout)
    traces = [replay(SPEC, genes, s) for s in validation_seeds(2004, 2)]
    assert all(analysis.utilities_match_trace(layout, genes, t) for t in traces)
    use = {u.code: u for u in analysis.behaviour_use(traces, layout.behaviours)}
    assert sum(u.share for u in use.values()) == pytest.approx(1.0)
    assert use["B4.1"].share == 0.0 and use["B4.1"].activations == 0
    assert use["B2.1"].front > use["B1.1"].front  # avoidance runs when something is ahead
    assert use["B3.1"].battery < use["B1.1"].battery  # charging runs when the battery is lower
    terms = analysis.dominant_terms(layout, genes, traces, k=3)
    assert {t.monomial for t in terms["B1.1"]} == {"1", "E", "x[B1.1]"}
    assert terms["B4.1"][0].monomial == "1" and terms["B4.1"][0].coefficient == -10.0
    switches = analysis.switches(traces, layout.behaviours)
    assert all(s.source != s.target for s in switches)
    pairs = {(s.source, s.target) for s in switches}
    assert ("B3.1", "B1.1") in pairs  # charged up, back to the task
    assert any(target == "B3.1" for _, target in pairs)
