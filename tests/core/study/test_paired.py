"""Equivalence, superiority and the two-level paired bootstrap, on data whose truth is known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from statsmodels.stats.weightstats import ttost_paired

from core.study.paired import (
    EQUIVALENCE_MARGIN_M,
    paired_bootstrap,
    superiority,
    tost,
)
from core.study.statistics import rng_for


def _study(
    truth: float, seeds: int = 10, episodes: int = 50, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Evolved (seeds x episodes) and a baseline (episodes) on common episodes: each episode has
    a difficulty both meet, each seed an offset, each (seed, episode) its own noise."""
    rng = np.random.default_rng(seed)
    difficulty = rng.normal(0, 3.0, episodes)
    baseline = 15 + difficulty + rng.normal(0, 1.5, episodes)
    evolved = (
        15 + truth + difficulty[None, :] + rng.normal(0, 0.3, (seeds, 1))
        + rng.normal(0, 1.5, (seeds, episodes))
    )  # fmt: skip
    return evolved, baseline


def test_tost_gives_statsmodels_ttost_paired_p_values() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(10, 1, 12), rng.normal(10.2, 1, 12)
    ours = tost(a - b, 1.0)
    p, lower, upper = ttost_paired(a, b, -1.0, 1.0)
    assert ours.p == pytest.approx(p, rel=1e-12)
    assert ours.p_lower == pytest.approx(lower[1], rel=1e-12)
    assert ours.p_upper == pytest.approx(upper[1], rel=1e-12)


def test_tost_declares_equivalence_only_when_the_truth_is_inside_the_margin() -> None:
    rng = np.random.default_rng(4)
    assert tost(rng.normal(0.1, 0.5, 20)).p < 0.05
    assert tost(rng.normal(2.0, 0.5, 20)).p > 0.5


def test_superiority_gives_scipys_paired_one_sided_tests() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.normal(11, 1, 10), rng.normal(10, 1, 10)
    ours = superiority(a - b)
    assert ours.p_t == pytest.approx(stats.ttest_rel(a, b, alternative="greater").pvalue)
    w = stats.wilcoxon(a, b, alternative="greater", method="exact")
    assert ours.p_signed_rank == pytest.approx(w.pvalue) and ours.method == "exact"
    shifted = superiority(a - b, margin=0.5)
    assert shifted.p_t == pytest.approx(stats.ttest_1samp(a - b, 0.5, alternative="greater").pvalue)


def test_superiority_of_ten_positive_differences_reaches_the_exact_floor() -> None:
    assert superiority(np.arange(1.0, 11.0)).p_signed_rank == pytest.approx(2.0**-10)


def test_paired_bootstrap_decides_superiority_when_the_truth_is_two_metres() -> None:
    evolved, baseline = _study(truth=2.0)
    result = paired_bootstrap(evolved, baseline, rng_for(1, "sup"))
    assert result.superior and result.p_superiority < 0.001
    assert not result.equivalent and result.low < 2.0 < result.high


def test_paired_bootstrap_decides_equivalence_when_the_truth_is_zero() -> None:
    evolved, baseline = _study(truth=0.0)
    result = paired_bootstrap(evolved, baseline, rng_for(1, "eq"))
    assert result.margin == EQUIVALENCE_MARGIN_M
    assert result.equivalent and -1 < result.low_90 < result.high_90 < 1
    assert not result.superior


def test_paired_bootstrap_with_one_seed_is_scipys_percentile_bootstrap() -> None:
    rng = np.random.default_rng(6)
    a, b = rng.normal(12, 2, 40), rng.normal(11, 2, 40)
    ours = paired_bootstrap(a, b, rng_for(2, "one"), resamples=20000)
    ref = stats.bootstrap(
        (a - b,), np.mean, n_resamples=20000, method="percentile", rng=np.random.default_rng(7)
    ).confidence_interval
    width = ref.high - ref.low
    assert ours.low == pytest.approx(ref.low, abs=0.05 * width)
    assert ours.high == pytest.approx(ref.high, abs=0.05 * width)


def test_paired_bootstrap_carries_the_baseline_episode_variance() -> None:
    rng = np.random.default_rng(8)
    baseline = rng.normal(15, 2, 30)
    evolved = np.full((10, 30), 16.0)  # no spread of its own: all spread is the baseline's
    result = paired_bootstrap(evolved, baseline, rng_for(3, "carry"))
    se = baseline.std(ddof=1) / np.sqrt(30)
    assert result.high - result.low == pytest.approx(2 * 1.96 * se, rel=0.25)
    # The baseline treated as one exact value would leave no interval at all.
    exact = paired_bootstrap(evolved, np.full(30, baseline.mean()), rng_for(3, "carry"))
    assert exact.high - exact.low == pytest.approx(0.0, abs=1e-9)


def _coverage(scheme: str, trials: int = 100) -> tuple[float, float]:
    covered = false_superiority = 0
    for k in range(trials):
        evolved, baseline = _study(truth=0.0, seed=100 + k)
        r = paired_bootstrap(evolved, baseline, rng_for(k, scheme), resamples=999, scheme=scheme)  # type: ignore[arg-type]
        covered += r.low <= 0.0 <= r.high
        false_superiority += r.superior
    return covered / trials, false_superiority / trials


def test_crossed_bootstrap_intervals_cover_the_truth_and_hold_their_size() -> None:
    coverage, size = _coverage("crossed")
    assert coverage >= 0.9 and size <= 0.08


def test_nested_bootstrap_undercovers_when_all_seeds_share_the_episodes() -> None:
    # Why "crossed" is the default: common episodes make the baseline's noise one shared draw.
    coverage, _ = _coverage("nested")
    assert coverage < _coverage("crossed")[0] and coverage < 0.9


def test_paired_bootstrap_is_a_function_of_its_inputs_and_seed() -> None:
    evolved, baseline = _study(truth=0.5)
    one = paired_bootstrap(evolved, baseline, rng_for(9, "same"))
    assert one == paired_bootstrap(evolved, baseline, rng_for(9, "same"))
    assert one != paired_bootstrap(evolved, baseline, rng_for(10, "same"))


def test_paired_bootstrap_refuses_baselines_on_other_episodes() -> None:
    with pytest.raises(ValueError, match="same episodes"):
        paired_bootstrap(np.zeros((3, 5)), np.zeros(4), rng_for(0, "x"))
    with pytest.raises(ValueError, match="margin"):
        paired_bootstrap(np.zeros((3, 5)), np.zeros(5), rng_for(0, "x"), margin=0.0)
