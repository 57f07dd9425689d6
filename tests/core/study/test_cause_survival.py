"""Survival by cause of death (core/study/cause_survival.py), on constructed lives."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.study.cause_survival import compare_by_cause, newcombe, rmst_difference, wilson
from core.study.deaths import Lives
from core.study.survival import kaplan_meier

HORIZON = 6.0


def _lives(ends: list[tuple[float, str]], horizon_s: float = HORIZON) -> Lives:
    """Lives from (time, cause) pairs, "survived" for a copy that reached the horizon."""
    return Lives(
        time_s=np.array([t for t, _ in ends]),
        died=np.array([c != "survived" for _, c in ends]),
        cause=tuple(c for _, c in ends),
        copy_fitness=np.zeros((len(ends), 1)),
        termination=np.zeros((len(ends), 1), dtype=np.int8),
        deaths=(),
        horizon_s=horizon_s,
    )


def test_wilson_and_newcombe_intervals_match_newcombes_published_example() -> None:
    # Newcombe (1998), Statistics in Medicine 17, 873-890: 56/70 against 48/80, method 10.
    low, high = newcombe(56, 70, 48, 80)
    assert (round(low, 4), round(high, 4)) == (0.0524, 0.3339)
    w_low, w_high = wilson(56, 70)
    assert (round(w_low, 4), round(w_high, 4)) == (0.6918, 0.877)  # by hand from the formula


def test_a_cause_that_kills_one_group_early_is_a_detectable_cause_specific_difference() -> None:
    a = _lives([(0.5 + 0.1 * k, "moving") for k in range(20)] + [(HORIZON, "survived")] * 10)
    b = _lives([(HORIZON, "survived")] * 25 + [(4.0 + 0.1 * k, "battery") for k in range(5)])
    records = {r["cause"]: r for r in compare_by_cause(a, b)}
    moving = records["moving"]
    assert moving["test"] == "log-rank, other endings censored"
    assert moving["p_holm"] < 0.05 and moving["significant"]
    assert moving["share_killed"] == [20 / 30, 0.0]
    assert moving["low"] < moving["effect"] < moving["high"] and moving["low"] > 0
    assert records["wall"]["p"] is None and "killed no robot" in records["wall"]["reason"]
    json.dumps(list(records.values()), allow_nan=False)


def test_holm_runs_across_the_causes_that_could_be_tested() -> None:
    a = _lives([(1.0, "moving"), (2.0, "battery"), (HORIZON, "survived"), (3.0, "stationary")])
    b = _lives([(1.5, "moving"), (HORIZON, "survived"), (2.5, "battery"), (HORIZON, "survived")])
    records = compare_by_cause(a, b)
    tested = [r for r in records if r["p"] is not None]
    assert {r["cause"] for r in tested} == {"moving", "battery", "stationary"}
    assert all(r["p_holm"] >= r["p"] for r in tested)
    assert not any(r["significant"] for r in tested)


def test_groups_from_episodes_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="same length"):
        compare_by_cause(_lives([(1.0, "moving")]), _lives([(1.0, "moving")], horizon_s=8.0))


def test_the_rmst_difference_is_the_kaplan_meier_areas_difference_with_an_interval() -> None:
    a = _lives([(0.5 + 0.2 * k, "moving") for k in range(15)] + [(HORIZON, "survived")] * 5)
    b = _lives([(2.0 + 0.1 * k, "wall") for k in range(10)] + [(HORIZON, "survived")] * 10)
    km_a = kaplan_meier(a.time_s, a.died, HORIZON)
    km_b = kaplan_meier(b.time_s, b.died, HORIZON)
    d = rmst_difference(a, b, np.random.default_rng(1), resamples=2000)
    assert d["estimate"] == pytest.approx(km_a["rmst_s"] - km_b["rmst_s"])
    assert d["low"] < d["estimate"] < d["high"] < 0
