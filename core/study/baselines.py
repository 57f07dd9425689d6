"""Organisers the evolved ones are compared with, written as chromosomes of the same layout.

Both baselines are ordinary chromosomes, so they are evaluated by exactly the same code as
evolved organisers (`core.evaluation.evaluate`), on the same validation environments.

- The hand-coded organiser is the rule a roboticist would write: run the task behaviour;
  avoid when the front sensors see something; charge when the battery runs low, until it is
  nearly full; never scout. Thresholds on battery and front sensors are linear utilities, and
  the charging hysteresis uses the task behaviour's abstract variable (eq. 9), which is
  non-zero exactly while the task behaviour runs.
- Random organisers are chromosomes drawn like the GA's generation 0.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from core.behaviours.registry import BEHAVIOURS
from core.ga.config import GAConfig
from core.ga.operators import GeneRanges, initial_population, initial_population_in
from core.rng import STREAM_BASELINE
from core.spec import ExperimentSpec
from core.um.encoding import encode_natural
from core.um.genome import GenomeLayout

FRONT_SENSORS = tuple(f"S{k}" for k in range(6))
NEVER = -10.0  # a constant utility no rule ever falls to: the behaviour is never chosen


@dataclass(frozen=True)
class HandCodedRule:
    """Thresholds of the hand-coded organiser (docs/MODEL.md, section 'Study baselines')."""

    battery_low: float = 0.25  # start charging below this
    battery_high: float = 0.9  # resume the task once charged above this
    front_threshold: float = 0.04  # avoid when the six front readings sum above this
    avoid_gain: float = 100.0  # steepness: avoidance outbids the task just above the threshold


def hand_coded_chromosome(layout: GenomeLayout, rule: HandCodedRule | None = None) -> np.ndarray:
    """The hand-coded organiser for any behaviour list with a task and a zero-utility charger.

    The first task and the first avoidance behaviour listed are used; every other behaviour
    with a utility gets a constant utility that never wins.

    Utilities (charging fixed at 0):
      task  U = E - battery_high + x_task, x_task = battery_high - battery_low while it runs,
            so a running task continues down to battery_low, and a stopped one restarts only
            above battery_high;
      avoid U = avoid_gain * (S0 + ... + S5 - front_threshold).
    The defaults are the best of a small sweep (front threshold 0.02-0.08, battery_low
    0.15-0.35, battery_high 0.5-0.9, gain 20 or 100) on 16 environments of seed 999, which no
    study validation uses.
    """
    rule = rule or HandCodedRule()
    if layout.zero_utility is None or BEHAVIOURS[layout.zero_utility].family != "charge":
        raise ValueError(
            "the hand-coded organiser needs a charging behaviour as the zero-utility one; "
            f"this layout fixes {layout.zero_utility!r}"
        )
    task = next(c for c in layout.utility_behaviours if BEHAVIOURS[c].is_task)
    avoid = next((c for c in layout.utility_behaviours if BEHAVIOURS[c].family == "avoid"), None)
    genes = np.zeros(layout.n_genes)
    for gene in layout.genes:
        if gene.kind == "abstract":
            if gene.behaviour == task and gene.b_index == 1:
                genes[gene.index] = rule.battery_high - rule.battery_low
            continue
        value: float | None = None
        if gene.behaviour == task:
            value = {"1": -rule.battery_high, "E": 1.0, f"x[{task}]": 1.0}.get(gene.monomial or "")
        elif gene.behaviour == avoid:
            if gene.monomial == "1":
                value = -rule.avoid_gain * rule.front_threshold
            else:
                value = rule.avoid_gain if gene.monomial in FRONT_SENSORS else None
        elif gene.monomial == "1":
            value = NEVER
        if value is not None:
            genes[gene.index] = value
    # Written in raw variables with a linear b3; the layout's encoding (scaled variables,
    # log-encoded rates) turns it into the genes of the same organiser.
    return encode_natural(layout, genes)


def random_chromosomes(
    layout: GenomeLayout, ga: GAConfig, n: int, seed: int, ranges: GeneRanges | None = None
) -> np.ndarray:
    """n organisers drawn as the GA draws generation 0, from the study's baseline stream.

    `ranges`: the spec's gene intervals (`core.evolution.gene_ranges(spec)`); None means
    [-init_range, init_range] for every gene, the first edition's (identical draws)."""
    sequence = np.random.SeedSequence(entropy=seed, spawn_key=(STREAM_BASELINE,))
    rng = np.random.default_rng(sequence)
    if ranges is None:
        return initial_population(rng, n, layout.n_genes, ga.init_range)
    return initial_population_in(rng, n, ranges)


#: The thresholds searched when the rule is re-tuned; the first-edition rule is one of them.
RULE_GRID: dict[str, tuple[float, ...]] = {
    "battery_low": (0.1, 0.15, 0.25, 0.35),
    "battery_high": (0.5, 0.6, 0.75, 0.9),
    "front_threshold": (0.02, 0.04, 0.08),
    "avoid_gain": (20.0, 100.0),
}


@dataclass(frozen=True)
class RuleTuning:
    """The hand-coded rule re-tuned on tuning environments."""

    rules: tuple[HandCodedRule, ...]  # the grid, the first-edition rule first
    scores: np.ndarray  # (R,) measure I, mean over the tuning episodes
    chosen: int  # the best score, the earliest (so the untuned rule) on a tie
    episodes: int

    @property
    def rule(self) -> HandCodedRule:
        return self.rules[self.chosen]

    def describe(self) -> dict[str, Any]:
        return {
            "episodes": self.episodes,
            "measure": "I",
            "grid": {k: list(v) for k, v in RULE_GRID.items()},
            "untuned": asdict(self.rules[0]) | {"score": float(self.scores[0])},
            "tuned": asdict(self.rule) | {"score": float(self.scores[self.chosen])},
            "table": [
                asdict(r) | {"score": float(s)}
                for r, s in zip(self.rules, self.scores, strict=True)
            ],
        }


def rule_grid() -> list[HandCodedRule]:
    """Every rule of RULE_GRID with battery_low < battery_high, the first-edition rule first."""
    default = HandCodedRule()
    rules = [
        HandCodedRule(low, high, front, gain)
        for low, high, front, gain in itertools.product(*RULE_GRID.values())
        if low < high
    ]
    return [default, *(r for r in rules if r != default)]


def tune_hand_coded(
    spec: ExperimentSpec, seeds: list[int], rules: list[HandCodedRule] | None = None
) -> RuleTuning:
    """The rule of the grid with the best measure I over the episodes `seeds` (tuning
    environments), evaluated with the spec's model; ties keep the earlier rule."""
    from core.evaluation.organiser import genome_layout  # late: core.evaluation imports spec
    from core.study.validation import validate

    rules = rules or rule_grid()
    layout = genome_layout(spec.organiser)
    genes = np.stack([hand_coded_chromosome(layout, r) for r in rules])
    scores = validate(spec, genes, seeds).measure_i
    return RuleTuning(tuple(rules), scores, int(np.argmax(scores)), len(seeds))
