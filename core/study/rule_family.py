"""The hand-coded family: rules a roboticist would write, as chromosomes of the same layout.

The first-edition rule (`core.study.baselines.HandCodedRule`: run the task, avoid on the front
six sensors, charge between two battery thresholds, never scout) is one member
(`FamilyRule.from_rule`); the others add what that rule lacks (issue 23):

- **avoidance on every sensor**: the avoidance trigger weighs the side sensors S0, S5 (at
  +-90 degrees) and the rear ones S6, S7 separately from the front four S1-S4. B2.2 drives
  forward at full speed on a rear reading, so for it a rear trigger is a flight;
- **flight in the task**: a reading on the rear (or side) sensors raises the task's utility,
  so the task, which drives forward, away from what approaches from behind, outbids charging
  (a charging robot stands still, the first-edition rule's commonest death) and scouting;
- **scouting that is not a constant**: U_scout = bias + near (S0 + S5 + S6 + S7)
  - front (S1 + S2 + S3 + S4) + battery E + x_scout, with x_scout = hold exp(-rate t) while
  scouting (eq. 9, b1 = 0, b2 = hold, b3 = rate): "look around when something is near at the
  side or behind and the way ahead is clear", and with a battery term and a positive bias the
  schedule "look around after each charge"; the hold keeps a burst going for about
  ln(hold / margin) / rate seconds once it has started.

Every utility is linear in the state variables, written in raw variables with a linear b3 and
encoded for the layout by `core.um.encoding.encode_natural`, as the first-edition rule is, so
the family's members are evaluated by exactly the code that evaluates evolved organisers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from core.behaviours.registry import BEHAVIOURS
from core.study.baselines import NEVER, HandCodedRule
from core.um.encoding import encode_natural
from core.um.genome import GenomeLayout

SIDE_SENSORS = ("S0", "S5")
FRONT_FOUR = ("S1", "S2", "S3", "S4")
REAR_SENSORS = ("S6", "S7")
#: battery_high is kept at least this far above battery_low (the hysteresis stays a band).
MIN_BAND = 0.02


@dataclass(frozen=True)
class FamilyRule:
    """One member of the hand-coded family; the defaults are the first-edition rule."""

    battery_low: float = 0.25  # start charging below this
    battery_high: float = 0.9  # resume the task once charged above this
    front_threshold: float = 0.04  # avoid when the weighted readings sum above this
    avoid_gain: float = 100.0  # steepness of the avoidance utility
    side_weight: float = 1.0  # weight of S0, S5 in the avoidance trigger (front four: 1)
    rear_weight: float = 0.0  # weight of S6, S7 in the avoidance trigger
    flee_rear: float = 0.0  # task utility per unit of S6 + S7 (flight forward)
    flee_side: float = 0.0  # task utility per unit of S0 + S5
    scout_bias: float = NEVER  # the scouting utility's constant (NEVER: it never wins)
    scout_near: float = 0.0  # scouting utility per unit of S0 + S5 + S6 + S7
    scout_front: float = 0.0  # minus this per unit of S1 + ... + S4 (scout when ahead is clear)
    scout_battery: float = 0.0  # scouting utility per unit of battery E
    scout_hold: float = 0.0  # x_scout = scout_hold exp(-scout_rate t) while scouting
    scout_rate: float = 0.0  # 1/s

    @classmethod
    def from_rule(cls, rule: HandCodedRule) -> FamilyRule:
        """The family member that is the first-edition rule `rule`."""
        return cls(
            battery_low=rule.battery_low,
            battery_high=rule.battery_high,
            front_threshold=rule.front_threshold,
            avoid_gain=rule.avoid_gain,
        )

    def to_json(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Parameter:
    """A family parameter's search interval; `log`: searched on a log scale."""

    name: str
    low: float
    high: float
    log: bool = False

    def to_unit(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.low)) / (
                math.log(self.high) - math.log(self.low)
            )
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        u = min(1.0, max(0.0, float(u)))
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


#: The box the family is searched in; the first-edition rule lies inside it (a test checks).
#: Sensor readings of a near obstacle are a few hundredths (a part at 4 cm adds 0.008), so the
#: sensor weights reach 50: 50 x 0.02 outbids a battery a whole band below its threshold.
SEARCH_BOX: tuple[Parameter, ...] = (
    Parameter("battery_low", 0.05, 0.5),
    Parameter("battery_high", 0.3, 0.98),
    Parameter("front_threshold", 0.005, 0.2, log=True),
    Parameter("avoid_gain", 5.0, 200.0, log=True),
    Parameter("side_weight", 0.0, 2.0),
    Parameter("rear_weight", 0.0, 2.0),
    Parameter("flee_rear", 0.0, 50.0),
    Parameter("flee_side", 0.0, 50.0),
    Parameter("scout_bias", NEVER, 1.0),
    Parameter("scout_near", 0.0, 50.0),
    Parameter("scout_front", 0.0, 50.0),
    Parameter("scout_battery", -2.0, 2.0),
    Parameter("scout_hold", 0.0, 2.0),
    Parameter("scout_rate", 0.0, 5.0),
)
assert [p.name for p in SEARCH_BOX] == [f.name for f in fields(FamilyRule)]


def to_unit(rule: FamilyRule) -> np.ndarray:
    """The rule's coordinates in the unit cube of SEARCH_BOX."""
    values = asdict(rule)
    return np.array([p.to_unit(values[p.name]) for p in SEARCH_BOX])


def from_unit(u: np.ndarray) -> FamilyRule:
    """The rule at unit-cube coordinates `u` (clipped to the cube); battery_high is raised to
    battery_low + MIN_BAND where it is not above it."""
    values = {p.name: p.from_unit(x) for p, x in zip(SEARCH_BOX, u, strict=True)}
    values["battery_high"] = max(values["battery_high"], values["battery_low"] + MIN_BAND)
    return FamilyRule(**values)


def _first(layout: GenomeLayout, test: Any) -> str | None:
    return next((c for c in layout.utility_behaviours if test(BEHAVIOURS[c])), None)


def family_chromosome(layout: GenomeLayout, rule: FamilyRule) -> np.ndarray:
    """The chromosome of `rule` for any layout with a task and a zero-utility charger.

    The first task, avoidance and scouting behaviours listed get the rule's utilities; every
    other behaviour with a utility a constant that never wins. For `FamilyRule.from_rule(r)`
    it is `hand_coded_chromosome(layout, r)` gene for gene.
    """
    if layout.zero_utility is None or BEHAVIOURS[layout.zero_utility].family != "charge":
        raise ValueError(
            "the hand-coded family needs a charging behaviour as the zero-utility one; "
            f"this layout fixes {layout.zero_utility!r}"
        )
    task = _first(layout, lambda b: b.is_task)
    if task is None:
        raise ValueError(f"the hand-coded family needs a task behaviour among {layout.behaviours}")
    avoid = _first(layout, lambda b: b.family == "avoid")
    scout = _first(layout, lambda b: b.family == "scout")
    g = rule.avoid_gain
    weights = {
        task: {"1": -rule.battery_high, "E": 1.0, f"x[{task}]": 1.0}
        | dict.fromkeys(REAR_SENSORS, rule.flee_rear)
        | dict.fromkeys(SIDE_SENSORS, rule.flee_side),
    }
    if avoid is not None:
        weights[avoid] = (
            {"1": -g * rule.front_threshold}
            | dict.fromkeys(FRONT_FOUR, g)
            | dict.fromkeys(SIDE_SENSORS, g * rule.side_weight)
            | dict.fromkeys(REAR_SENSORS, g * rule.rear_weight)
        )
    if scout is not None:
        weights[scout] = (
            # x_scout is 0 without a hold: its coefficient too, as in the first-edition rule
            {"1": rule.scout_bias, "E": rule.scout_battery}
            | ({f"x[{scout}]": 1.0} if rule.scout_hold else {})
            | dict.fromkeys((*SIDE_SENSORS, *REAR_SENSORS), rule.scout_near)
            | dict.fromkeys(FRONT_FOUR, -rule.scout_front)
        )
    abstract: dict[tuple[str, int | None], float] = {
        (task, 1): rule.battery_high - rule.battery_low
    }
    if scout is not None:
        abstract |= {(scout, 2): rule.scout_hold, (scout, 3): rule.scout_rate}
    genes = np.zeros(layout.n_genes)
    for gene in layout.genes:
        if gene.kind == "abstract":
            genes[gene.index] = abstract.get((gene.behaviour, gene.b_index), 0.0)
        elif gene.behaviour in weights:
            genes[gene.index] = weights[gene.behaviour].get(gene.monomial or "", 0.0)
        elif gene.monomial == "1":
            genes[gene.index] = NEVER
    return encode_natural(layout, genes)
