"""data.json `oracle` (issue 23 item 1): the headroom to the oracle organiser, per arm.

Four arms, each a behaviour set in an environment: the quartet; combination 1112 (B4.2 for
B4.1); the quartet without moving obstacles; the quartet with obstacles that also avoid
robots (`evaluation.obstacles_avoid: robots`). On every arm the oracle
(`core.study.oracle`), the evolved organisers and the arm's re-tuned hand-coded organiser meet
the same `oracle_episodes` broader-validation episodes (`broad_validation_seeds`, start poses
drawn per episode). The evolved organisers are the runs' reported ones: basic/I's, or
generality/1112's for 1112; the two arms without runs of their own take the quartet's, which
there meet an environment they did not evolve in (data.json says so per arm).

Per arm: each organiser's per-episode measure I and survival, the fraction of the headroom
(oracle - hand-coded) the evolved organisers close with its crossed bootstrap interval
(`core.study.headroom`), and two paired comparisons (evolved - hand-coded, evolved - oracle:
`core.study.paired.paired_bootstrap`), Holm across the table's eight; the one-sided tests
that the fraction is at least half, Holm across the arms; and `gap_sources`, the quartet's gap
to the oracle split into search, environment and function class from the arms' numbers
(`core.study.headroom.gap_sources`). The oracle is a greedy look-ahead, not a proof of a
bound: every number here is relative to it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study import statistics as st
from core.study.environments import STUDY_SEED, broad_validation_seeds
from core.study.headroom import HALF, gap_closed, gap_sources
from core.study.oracle import CHARGE_BELOW, EVERY, HORIZON_S, oracle_episodes
from core.study.paired import paired_bootstrap
from core.study.plan import QUARTET, combination_code
from core.study.rule_family import FamilyRule, family_chromosome
from core.study.validation import Validation, broad_validation_spec, validate
from server.study.runner import RunResult

if TYPE_CHECKING:
    from server.study.third_edition import StepContext

QUARTET_CODE = combination_code(QUARTET)
REFERENCE = (
    "a greedy look-ahead, not a proof of a bound: every `every` steps it simulates plans of at "
    "most one behaviour switch over `horizon_s` against the obstacles' known future and runs "
    "the best plan's first behaviour (docs/MODEL.md sect. 13); a longer horizon with a richer "
    "plan class, or a search over switching sequences, can only raise it"
)


@dataclass(frozen=True)
class Arm:
    name: str
    label: str  # for the report
    config: str  # whose runs' reported organisers are the evolved ones
    evaluation: Mapping[str, Any]  # changes to the runs' evaluation
    own_runs: bool  # the evolved organisers evolved in this arm's environment


ARMS: tuple[Arm, ...] = (
    Arm("quartet", "the quartet", "basic/I", {}, True),
    Arm("1112", "combination 1112", "generality/1112", {}, True),
    Arm(
        "no_moving_obstacles",
        "the quartet without moving obstacles",
        "basic/I",
        {"moving_obstacles": 0},
        False,
    ),
    Arm(
        "avoiding_obstacles",
        "the quartet with obstacles that also avoid robots",
        "basic/I",
        {"obstacles_avoid": "robots"},
        False,
    ),
)


def arm_spec(spec: ExperimentSpec, arm: Arm) -> ExperimentSpec:
    """The arm's broader-validation spec from one of its runs' specs."""
    evaluation = spec.evaluation.model_copy(update=dict(arm.evaluation))
    changed = ExperimentSpec.model_validate(spec.model_dump() | {"evaluation": evaluation})
    return broad_validation_spec(changed)


def _episodes(v: Validation) -> np.ndarray:
    """(B, K) measure I per organiser and episode."""
    return np.asarray(v.copy_fitness.sum(axis=2), dtype=np.float64)


def _organiser(v: Validation, b: int) -> dict[str, Any]:
    return {
        "measure_i": float(_episodes(v)[b].mean()),
        "survival": float(v.survival[b]),
        "behaviour_share": {
            c: float(s) for c, s in zip(v.behaviours, v.mean_share[b], strict=True)
        },
    }


def _comparison(a: np.ndarray, b: np.ndarray, what: str, seed_name: str) -> dict[str, Any]:
    boot = paired_bootstrap(a, b, st.rng_for(STUDY_SEED, seed_name)).to_json()
    return {"difference": what, "test": "paired bootstrap (crossed), two-sided", **boot}


def arm_numbers(
    arm: Arm,
    members: list[RunResult],
    reported: Mapping[str, np.ndarray],
    rule: FamilyRule,
    seeds: list[int],
    workers: int,
) -> dict[str, Any]:
    """One arm's oracle, evolved and hand-coded organisers on the same episodes."""
    spec = arm_spec(members[0].run.spec, arm)
    genes = np.stack([reported.get(r.run.key, r.best_chromosome) for r in members])
    evolved = validate(spec, genes, seeds)
    hand = validate(spec, family_chromosome(genome_layout(spec.organiser), rule)[None], seeds)
    oracle = oracle_episodes(spec, seeds, HORIZON_S, EVERY, CHARGE_BELOW, workers)
    e, h, o = _episodes(evolved), _episodes(hand)[0], _episodes(oracle.validation)[0]
    gap = gap_closed(e, h, o, st.rng_for(STUDY_SEED, f"oracle gap {arm.name}"))
    code = combination_code(tuple(spec.organiser.behaviours))
    return {
        "label": arm.label,
        "evaluation": dict(arm.evaluation),
        "evolved_from": f"the reported organisers of {arm.config} (seeds "
        f"{[r.run.seed for r in members]})"
        + ("" if arm.own_runs else ", which did not evolve in this arm's environment"),
        "own_runs": arm.own_runs,
        "hand_coded_from": f"baselines.combinations.{code}",
        "oracle": _organiser(oracle.validation, 0)
        | {
            "episodes": [float(x) for x in o],
            "decisions": sum(int(c.decisions.sum()) for c in oracle.costs),
            "look_ahead_robot_steps": sum(int(c.simulated.sum()) for c in oracle.costs),
            "executed_robot_steps": sum(int(c.executed.sum()) for c in oracle.costs),
            "look_ahead_steps_per_decision": oracle.steps_per_decision,
        },
        "evolved": {
            "measure_i": float(e.mean()),
            "per_seed": [float(x) for x in e.mean(axis=1)],
            "survival": float(evolved.survival.mean()),
            "episodes": e.tolist(),
        },
        "hand_coded": _organiser(hand, 0) | {"episodes": [float(x) for x in h]},
        "gap": gap.to_json(),
        "comparisons": [
            _comparison(e, h, "evolved - hand-coded", f"oracle {arm.name} evolved-hand"),
            _comparison(e, o, "evolved - oracle", f"oracle {arm.name} evolved-oracle"),
        ],
    }


def oracle_numbers(
    budget_episodes: int,
    results: Mapping[str, RunResult],
    reported: Mapping[str, np.ndarray],
    rules: Mapping[str, FamilyRule],
    workers: int | None = None,
) -> dict[str, Any] | None:
    """The `oracle` section (module docstring); None without oracle episodes or runs."""
    if budget_episodes <= 0 or QUARTET_CODE not in rules:
        return None
    seeds = broad_validation_seeds(budget_episodes)
    workers = workers or max(1, min(os.cpu_count() or 1, len(seeds)))
    arms: dict[str, Any] = {}
    missing: list[str] = []
    for arm in ARMS:
        members = sorted(
            (r for r in results.values() if r.run.config == arm.config), key=lambda r: r.run.seed
        )
        if not members:
            missing.append(arm.name)
            continue
        code = combination_code(tuple(members[0].run.spec.organiser.behaviours))
        rule = rules.get(code, rules[QUARTET_CODE])
        arms[arm.name] = arm_numbers(arm, members, reported, rule, seeds, workers)
    if not arms:
        return None
    return arms_section(arms, len(seeds)) | {"missing_arms": missing}


def arms_section(arms: dict[str, Any], episodes: int) -> dict[str, Any]:
    """The `oracle` section from its arms (`arm_numbers`' records): Holm across the table's
    comparisons and across the at-least-half tests (set in the arms' records), and where
    the quartet's gap lies."""
    comparisons = [c for a in arms.values() for c in a["comparisons"]]
    for c, p in zip(comparisons, st.holm([c["p_two_sided"] for c in comparisons]), strict=True):
        c["p_holm"] = p
    halves = [a["gap"] for a in arms.values() if a["gap"]["p_at_least_half"] is not None]
    for g, p in zip(halves, st.holm([g["p_at_least_half"] for g in halves]), strict=True):
        g["p_at_least_half_holm"] = p
    return {
        "gap_sources": sources(arms),
        "reference": REFERENCE,
        "settings": {"horizon_s": HORIZON_S, "every": EVERY, "charge_below": CHARGE_BELOW},
        "episodes": episodes,
        "environments": "broad validation: SeedSequence(2004, (VBR, k)), k < episodes, start "
        "poses drawn per episode (the first episodes of every validation of this edition)",
        "measure": "I",
        "closed": "(evolved - hand-coded) / (oracle - hand-coded), means over seeds and "
        "episodes; interval and one-sided p-values: crossed two-level bootstrap "
        "(core/study/headroom.py)",
        "half": HALF,
        "holm": "across the table's comparisons (two per arm); the at-least-half tests across "
        "the arms",
        "arms": arms,
        "look_ahead_robot_steps": sum(a["oracle"]["look_ahead_robot_steps"] for a in arms.values()),
    }


def sources(arms: Mapping[str, Any]) -> dict[str, Any] | None:
    """Where the quartet's gap to the oracle lies (`core.study.headroom.gap_sources`), from
    the arms' per-episode numbers; None without the quartet and its arm without moving
    obstacles."""
    if "quartet" not in arms or "no_moving_obstacles" not in arms:
        return None
    q, s = arms["quartet"], arms["no_moving_obstacles"]
    a = arms.get("avoiding_obstacles")
    rngs = {
        name: st.rng_for(STUDY_SEED, f"oracle gap source {name}")
        for name in ("search", "environment", "function_class", "blindness")
    }
    return gap_sources(
        q["evolved"]["episodes"],
        q["hand_coded"]["episodes"],
        q["oracle"]["episodes"],
        s["hand_coded"]["episodes"],
        s["oracle"]["episodes"],
        rngs,
        None if a is None else a["hand_coded"]["episodes"],
        None if a is None else a["oracle"]["episodes"],
    )


def oracle_step(context: StepContext) -> dict[str, Any] | None:
    """`third_edition.STEPS["oracle"]`."""
    return oracle_numbers(
        context.budget.oracle_episodes, context.results, context.reported, context.family_rules
    )
