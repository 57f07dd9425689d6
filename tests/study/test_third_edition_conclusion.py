"""The third edition's Conclusion states the issue's target with its tests: synthetic data.json
sections, made by the study's own analyses from per-episode values whose outcome is known, in
which the target is met or not, and the sentences the report writes from them."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from core.study.budgets import budget_for
from core.study.headroom import gap_closed
from core.study.paired import paired_bootstrap
from server.study.oracle import arms_section
from server.study.oracle_text import oracle_results
from server.study.third_edition import generality_tests, headline
from server.study.third_text import third_conclusion

SEEDS, EPISODES = 10, 12
ARMS = {
    "quartet": ("the quartet", True),
    "1112": ("combination 1112", True),
    "no_moving_obstacles": ("the quartet without moving obstacles", False),
    "avoiding_obstacles": ("the quartet with obstacles that also avoid robots", False),
}


def _noise(rng: np.random.Generator, shape: Any) -> np.ndarray:
    return rng.normal(0.0, 0.3, shape)


def _arm(label: str, own: bool, e: np.ndarray, h: np.ndarray, o: np.ndarray) -> dict[str, Any]:
    """One arm's record as server.study.oracle.arm_numbers writes it."""
    rng = np.random.default_rng(7)

    def comparison(b: np.ndarray, what: str) -> dict[str, Any]:
        return {"difference": what, **paired_bootstrap(e, b, rng).to_json()}

    return {
        "label": label,
        "own_runs": own,
        "oracle": {
            "measure_i": float(o.mean()),
            "survival": 1.0,
            "episodes": o.tolist(),
            "look_ahead_robot_steps": 0,
        },
        "evolved": {
            "measure_i": float(e.mean()),
            "per_seed": e.mean(axis=1).tolist(),
            "survival": 0.5,
            "episodes": e.tolist(),
        },
        "hand_coded": {"measure_i": float(h.mean()), "survival": 0.4, "episodes": h.tolist()},
        "gap": gap_closed(e, h, o, rng, resamples=2000).to_json(),
        "comparisons": [
            comparison(np.broadcast_to(h, e.shape), "evolved - hand-coded"),
            comparison(np.broadcast_to(o, e.shape), "evolved - oracle"),
        ],
    }


def synthetic(evolved_m: float) -> dict[str, Any]:
    """data.json's headline, oracle and generality_tests for evolved organisers at `evolved_m`
    against a re-tuned rule at 5 m and an oracle at 12 m on every arm (without moving
    obstacles the rule reaches 9 m), 10 seeds x 12 episodes."""
    rng = np.random.default_rng(11)
    hand = 5.0 + _noise(rng, EPISODES)
    evolved = evolved_m + _noise(rng, (SEEDS, EPISODES))
    oracle = 12.0 + _noise(rng, EPISODES)
    arms = {}
    for name, (label, own) in ARMS.items():
        h = hand + 4.0 if name == "no_moving_obstacles" else hand
        arms[name] = _arm(label, own, evolved, h, oracle)
    budget = replace(budget_for("reduced", 3), generality_family="per-combination")
    combinations = {"generality/1111": 0.0, "generality/1112": 2.0, "generality/1121": -2.0}
    configs: dict[str, Any] = {
        "basic/I": {
            "validation_i_episodes": evolved.tolist(),
            "hand_coded_i_episodes": hand.tolist(),
        }
    }
    for config, shift in combinations.items():
        configs[config] = {
            "validation_i_episodes": (5.0 + shift + _noise(rng, (SEEDS, EPISODES))).tolist(),
            "hand_coded_i_episodes": hand.tolist(),
        }
    data: dict[str, Any] = {
        "study_seed": 2004,
        "budget": {"name": budget.name, "edition": 3},
        "configs": configs,
        "generality": list(combinations),
        "oracle": arms_section(arms, EPISODES),
        "pending_steps": [],
    }
    data["headline"] = headline(data)
    data["generality_tests"] = generality_tests(data, budget)
    return data


def test_where_evolved_beats_the_designer_and_closes_half_the_gap_the_target_is_met() -> None:
    data = synthetic(evolved_m=10.0)
    assert data["headline"]["verdict"] == "superior"
    text = third_conclusion(data)
    assert "close at least half of the gap to the oracle in one arm): met;" in text
    assert "the evolved organisers do significantly beat the re-tuned designer" in text
    assert "one-sided superiority p < 0.001" in text
    assert "in 3 of 4 arms (the quartet, combination 1112" in text
    assert "Where the quartet's gap to the oracle" not in text


def test_where_evolved_falls_below_the_designer_the_conclusion_says_where_the_gap_lies() -> None:
    data = synthetic(evolved_m=3.0)
    text = third_conclusion(data)
    assert "close at least half of the gap to the oracle in one arm): not met;" in text
    assert "the evolved organisers do not significantly beat the re-tuned designer" in text
    assert "they close at least half of the gap to the oracle in 0 of 4 arms (one-sided" in text
    parts = data["oracle"]["gap_sources"]["parts"]
    # evolved 2 m below the rule (search), the rule 4 m further from the oracle with moving
    # obstacles (environment), 3 m of headroom left without them (function class)
    assert round(parts["search"]["estimate"]) == 2 and round(parts["environment"]["estimate"]) == 4
    assert round(parts["function_class"]["estimate"]) == 3
    assert "The gap lies detectably in search, environment and function class" in text
    for name in ("search", "environment", "function class"):
        assert f"{name} {parts[name.replace(' ', '_')]['estimate']:.2f} m [" in text
    assert "Holm p" in text and "blindness" in text


def test_the_conclusion_states_each_combinations_outcome_with_its_test() -> None:
    data = synthetic(evolved_m=3.0)
    text = third_conclusion(data)
    assert "Per combination (the test this budget names): Wilcoxon signed-rank" in text
    assert "(`umevo study paper --budget reduced`)" in text  # its own budget, the default edition
    assert (
        "the evolved organisers beat their re-tuned baseline in 1 of 3 combinations (1112" in text
    )
    assert "they score lower than it in 1 of 3 combinations (1121" in text
    assert "there is no detectable difference in the other 1 (1111; smallest Holm p" in text


def test_the_headroom_results_carry_the_gap_sources_whether_or_not_the_target_is_met() -> None:
    for evolved_m in (3.0, 10.0):
        assert "Where the quartet's gap to the oracle" in oracle_results(synthetic(evolved_m))
