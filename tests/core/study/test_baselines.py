"""Baselines: the hand-coded organiser's rules, and random organisers, as chromosomes."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.spec import OrganiserSpec
from core.study.baselines import HandCodedRule, hand_coded_chromosome, random_chromosomes
from core.study.plan import SCALING_SETS
from core.um.genome import split
from core.um.utility import utilities_reference

RULE = HandCodedRule()


def _choice(behaviours: tuple[str, ...], front: float, battery: float, active: str) -> str:
    """The behaviour the hand-coded organiser picks in a state (front = reading of S2 and S3)."""
    layout = genome_layout(OrganiserSpec(behaviours=behaviours))
    genes = hand_coded_chromosome(layout, RULE)
    coefficients, abstract = split(layout, genes)
    z = np.zeros(layout.n_variables)
    z[2] = z[3] = front / 2
    z[layout.battery_index] = battery
    if active in layout.utility_behaviours:
        slot = layout.utility_behaviours.index(active)
        b1, b2, _ = abstract.reshape(layout.n_utilities, 3)[slot]
        z[layout.first_abstract_index + slot] = b1 + b2  # eq. 9 at t = 0
    values = utilities_reference(
        z, layout.monomial_exponents, coefficients.reshape(layout.n_utilities, -1)
    )[0]
    utility = {c: 0.0 for c in layout.behaviours}
    utility.update(zip(layout.utility_behaviours, values, strict=True))
    return max(layout.behaviours, key=lambda c: utility[c])


@pytest.mark.parametrize("behaviours", [SCALING_SETS[4], ("B1.2", "B2.2", "B3.2", "B4.2")])
def test_hand_coded_runs_the_task_avoids_ahead_and_charges_with_hysteresis(
    behaviours: tuple[str, ...],
) -> None:
    task, avoid, charge, _ = behaviours
    assert _choice(behaviours, 0.0, 0.95, active=task) == task
    assert _choice(behaviours, 0.0, 0.5, active=task) == task  # a running task goes on ...
    assert _choice(behaviours, 0.0, 0.2, active=task) == charge  # ... down to battery_low
    assert _choice(behaviours, 0.0, 0.5, active=charge) == charge  # charging goes on ...
    assert _choice(behaviours, 0.0, 0.95, active=charge) == task  # ... up to battery_high
    assert _choice(behaviours, 2 * RULE.front_threshold, 0.95, active=task) == avoid
    assert _choice(behaviours, RULE.front_threshold / 2, 0.95, active=task) == task


def test_hand_coded_never_picks_the_extra_behaviours_of_the_eight_set() -> None:
    behaviours = SCALING_SETS[8]
    for front in (0.0, 0.5):
        for battery in (0.1, 0.5, 0.95):
            assert _choice(behaviours, front, battery, "B1.1") in {"B1.1", "B2.1", "B3.1"}


def test_hand_coded_refuses_a_layout_without_a_zero_utility_charger() -> None:
    layout = genome_layout(OrganiserSpec(behaviours=("B1.1", "B2.1"), zero_utility=None))
    with pytest.raises(ValueError, match="zero-utility"):
        hand_coded_chromosome(layout)


def test_random_organisers_are_reproducible_and_within_the_initial_range() -> None:
    layout = genome_layout(OrganiserSpec())
    from core.ga.config import GAConfig

    a = random_chromosomes(layout, GAConfig(), 5, seed=3)
    assert np.array_equal(a, random_chromosomes(layout, GAConfig(), 5, seed=3))
    assert not np.array_equal(a, random_chromosomes(layout, GAConfig(), 5, seed=4))
    assert a.shape == (5, layout.n_genes) and np.abs(a).max() <= 1.0


def test_the_rule_re_tuned_on_tuning_environments_is_at_least_as_good_as_the_untuned() -> None:
    from core.study.baselines import rule_grid, tune_hand_coded
    from core.study.environments import tuning_seeds
    from core.study.plan import BUDGETS, study_plan
    from core.study.validation import validate

    spec = study_plan(BUDGETS["reduced"])[0].spec
    rules = rule_grid()
    assert rules[0] == HandCodedRule() and len(set(rules)) == len(rules)
    assert all(r.battery_low < r.battery_high for r in rules)
    seeds = tuning_seeds(2)
    tuning = tune_hand_coded(spec, seeds, rules[:6])
    layout = genome_layout(spec.organiser)
    untuned = validate(spec, hand_coded_chromosome(layout)[None], seeds).measure_i[0]
    tuned = validate(spec, hand_coded_chromosome(layout, tuning.rule)[None], seeds).measure_i[0]
    assert tuned >= untuned and tuning.scores[0] == untuned
    assert tuning.scores[tuning.chosen] == tuning.scores.max() == tuned
    described = tuning.describe()
    assert described["untuned"]["score"] <= described["tuned"]["score"]
    assert len(described["table"]) == 6
