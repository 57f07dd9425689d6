"""The share of the headroom to the oracle that the evolved organisers close, with its
crossed bootstrap interval (core/study/headroom.py)."""

from __future__ import annotations

import numpy as np
import pytest

from core.study.headroom import HALF, SOURCES, gap_closed, gap_sources


def _rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_the_share_closed_is_the_evolved_gain_over_the_designer_per_metre_of_headroom() -> None:
    hand = np.array([10.0, 12.0, 14.0, 12.0])
    oracle = hand + 20.0
    evolved = np.stack([hand + 4.0, hand + 6.0])  # 5 m above the designer on average
    gap = gap_closed(evolved, hand, oracle, _rng(), resamples=999)
    assert gap.headroom_m == pytest.approx(20.0)
    assert gap.closed == pytest.approx(0.25)
    assert gap.remaining_m == pytest.approx(15.0)
    assert gap.low is not None and gap.high is not None
    assert 0.2 - 1e-9 <= gap.low <= 0.25 <= gap.high <= 0.3 + 1e-9  # the seeds span 4-6 m
    assert gap.p_positive is not None and gap.p_positive < 0.01
    assert gap.p_at_least_half is not None and gap.p_at_least_half > 0.99  # far below half
    assert (gap.seeds, gap.episodes, gap.resamples_without_headroom) == (2, 4, 0)


def test_an_organiser_near_the_oracle_closes_more_than_half_significantly() -> None:
    rng = np.random.default_rng(1)
    hand = rng.normal(10.0, 1.0, 20)
    oracle = hand + 10.0 + rng.normal(0.0, 0.5, 20)
    evolved = oracle - 1.0 + rng.normal(0.0, 0.5, (5, 20))
    gap = gap_closed(evolved, hand, oracle, _rng(), resamples=999)
    assert gap.closed is not None and gap.closed > HALF
    assert gap.p_at_least_half is not None and gap.p_at_least_half < 0.01


def test_without_headroom_there_is_no_share_and_no_test() -> None:
    hand = np.array([5.0, 6.0, 7.0])
    gap = gap_closed(np.stack([hand, hand]), hand, hand - 1.0, _rng(), resamples=200)
    assert gap.closed is None and gap.low is None and gap.p_at_least_half is None
    assert gap.resamples_without_headroom == 200
    assert gap.headroom_m == pytest.approx(-1.0)


def test_all_three_organisers_must_meet_the_same_episodes() -> None:
    with pytest.raises(ValueError, match="same episodes"):
        gap_closed(np.zeros((2, 3)), np.zeros(4), np.ones(4), _rng())
    with pytest.raises(ValueError, match="one value per episode"):
        gap_closed(np.zeros((2, 4)), np.zeros(4), np.ones(3), _rng())


def test_the_gap_sources_sum_to_the_gap_and_name_search_environment_and_function_class() -> None:
    rng = np.random.default_rng(3)
    episodes = 12
    hand = 5.0 + rng.normal(0, 0.3, episodes)
    oracle = 12.0 + rng.normal(0, 0.3, episodes)
    evolved = 3.0 + rng.normal(0, 0.3, (6, episodes))
    hand_static, oracle_static = hand + 3.0, oracle - 1.0  # the headroom 4 m smaller
    names = ("search", "environment", "function_class", "blindness")
    rngs = {n: np.random.default_rng(k) for k, n in enumerate(names)}
    g = gap_sources(evolved, hand, oracle, hand_static, oracle_static, rngs, hand + 1.0, oracle)
    parts = g["parts"]
    assert sum(parts[n]["estimate"] for n in SOURCES) == pytest.approx(g["gap_m"])
    assert g["gap_m"] == pytest.approx(oracle.mean() - evolved.mean())
    assert parts["search"]["estimate"] == pytest.approx(hand.mean() - evolved.mean())
    assert parts["environment"]["estimate"] == pytest.approx(4.0)
    assert parts["function_class"]["estimate"] == pytest.approx(oracle.mean() - hand.mean() - 4.0)
    assert parts["blindness"]["estimate"] == pytest.approx(1.0)
    assert all(parts[n]["p_holm"] < 0.05 for n in names)
