"""The hand-coded family: the first-edition rule is a member, and its new terms act as designed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.spec import OrganiserSpec
from core.study.baselines import HandCodedRule, hand_coded_chromosome
from core.study.plan import SCALING_SETS, generality_combinations
from core.study.rule_family import (
    SEARCH_BOX,
    FamilyRule,
    family_chromosome,
    from_unit,
    to_unit,
)
from core.um.genome import split
from core.um.utility import utilities_reference

COMBINATIONS = [*generality_combinations(), SCALING_SETS[6], SCALING_SETS[8]]


@pytest.mark.parametrize("behaviours", COMBINATIONS, ids=lambda c: "/".join(c))
@pytest.mark.parametrize(
    "options",
    [{}, {"variable_scaling": "normalised", "rate_encoding": "log"}],
    ids=["first-edition encoding", "normalised+log"],
)
def test_first_edition_rules_are_members_of_the_family_gene_for_gene(
    behaviours: tuple[str, ...], options: dict[str, str]
) -> None:
    layout = genome_layout(OrganiserSpec(behaviours=behaviours, **options))
    for rule in (HandCodedRule(), HandCodedRule(0.35, 0.5, 0.02, 20.0)):
        family = family_chromosome(layout, FamilyRule.from_rule(rule))
        assert np.array_equal(family, hand_coded_chromosome(layout, rule))


def test_the_first_edition_rule_lies_inside_the_search_box() -> None:
    u = to_unit(FamilyRule())
    assert u.shape == (len(SEARCH_BOX),)
    assert ((u >= 0) & (u <= 1)).all()
    back = from_unit(u)
    for name, value in FamilyRule().to_json().items():
        assert getattr(back, name) == pytest.approx(value, abs=1e-12)


def test_from_unit_keeps_battery_high_above_battery_low() -> None:
    u = np.zeros(len(SEARCH_BOX))
    u[0] = 1.0  # battery_low at its top, 0.5; battery_high at its bottom, 0.3
    rule = from_unit(u)
    assert rule.battery_high > rule.battery_low


def _choice(
    rule: FamilyRule, behaviours: tuple[str, ...], readings: dict[int, float], battery: float,
    active: str | None,
) -> str:  # fmt: skip
    """The behaviour `rule` picks with these sensor readings and battery, `active` running."""
    layout = genome_layout(OrganiserSpec(behaviours=behaviours))
    coefficients, abstract = split(layout, family_chromosome(layout, rule))
    z = np.zeros(layout.n_variables)
    for k, value in readings.items():
        z[k] = value
    z[layout.battery_index] = battery
    if active in layout.utility_behaviours:
        slot = layout.utility_behaviours.index(active)
        b1, b2, _ = abstract.reshape(layout.n_utilities, 3)[slot]
        z[layout.first_abstract_index + slot] = b1 + b2  # eq. 9 at t = 0
    values = utilities_reference(
        z, layout.monomial_exponents, coefficients.reshape(layout.n_utilities, -1)
    )[0]
    utility = dict.fromkeys(layout.behaviours, 0.0)
    utility.update(zip(layout.utility_behaviours, values, strict=True))
    return max(layout.behaviours, key=lambda c: utility[c])


QUARTET = SCALING_SETS[4]


def test_a_fleeing_rule_leaves_the_charger_when_something_comes_from_behind() -> None:
    fleeing = replace(FamilyRule(), flee_rear=40.0)
    behind = {6: 0.02, 7: 0.02}
    # Charging (battery between the thresholds, the task stopped): the old rule stays put.
    assert _choice(FamilyRule(), QUARTET, behind, 0.5, "B3.1") == "B3.1"
    assert _choice(fleeing, QUARTET, behind, 0.5, "B3.1") == "B1.1"
    assert _choice(fleeing, QUARTET, {}, 0.5, "B3.1") == "B3.1"


def test_rear_weight_makes_avoidance_fire_on_the_rear_sensors() -> None:
    rule = replace(FamilyRule(), rear_weight=1.0)
    behind = {6: 0.05}
    assert _choice(FamilyRule(), QUARTET, behind, 0.95, "B1.1") == "B1.1"
    assert _choice(rule, QUARTET, behind, 0.95, "B1.1") == "B2.1"


def test_a_scouting_rule_scouts_when_something_is_near_and_the_way_ahead_is_clear() -> None:
    scout = replace(
        FamilyRule(), scout_bias=0.0, scout_near=40.0, scout_front=40.0, side_weight=0.0
    )
    side, behind = {0: 0.05}, {6: 0.05}
    assert _choice(FamilyRule(), QUARTET, behind, 0.95, None) == "B1.1"  # never scouts
    assert _choice(scout, QUARTET, behind, 0.95, None) == "B4.1"
    assert _choice(scout, QUARTET, side, 0.95, None) == "B4.1"
    assert _choice(scout, QUARTET, {}, 0.95, None) == "B1.1"
    assert _choice(scout, QUARTET, side | {2: 0.06, 3: 0.06}, 0.95, None) == "B2.1"


def test_a_scouting_burst_holds_through_its_own_abstract_variable() -> None:
    rule = replace(FamilyRule(), scout_bias=-0.05, scout_hold=1.0, scout_rate=1.0)
    # Without the burst the task (E - 0.9 > -0.05) wins; once scouting, x_scout = 1 holds it.
    assert _choice(rule, QUARTET, {}, 0.95, None) == "B1.1"
    assert _choice(rule, QUARTET, {}, 0.95, "B4.1") == "B4.1"


def test_the_family_needs_a_charger_as_zero_utility() -> None:
    layout = genome_layout(OrganiserSpec(behaviours=QUARTET, zero_utility=None))
    with pytest.raises(ValueError, match="zero-utility"):
        family_chromosome(layout, FamilyRule())
