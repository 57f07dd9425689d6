"""Sizes and power of the study's families, checked against scipy and simulation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from core.study import statistics as st
from core.study.budgets import budget_for
from core.study.paired import tost
from core.study.power import (
    can_decide,
    generality_design,
    holm_floor,
    min_seeds,
    min_seeds_for_power,
    seed_mean_sd,
    smallest_p_mann_whitney,
    smallest_p_signed_rank,
    superiority_power,
    tost_power,
)


@pytest.mark.parametrize("n", [5, 8, 10])
def test_smallest_signed_rank_p_is_scipys_exact_p_when_every_difference_is_positive(n: int) -> None:
    d = np.arange(1.0, n + 1)
    assert smallest_p_signed_rank(n) == pytest.approx(stats.wilcoxon(d, method="exact").pvalue)
    one = stats.wilcoxon(d, method="exact", alternative="greater").pvalue
    assert smallest_p_signed_rank(n, "one-sided") == pytest.approx(one)


def test_smallest_mann_whitney_p_is_scipys_exact_p_for_separated_samples() -> None:
    a, b = np.arange(5.0), np.arange(10.0, 17.0)
    p = stats.mannwhitneyu(a, b, method="exact").pvalue
    assert smallest_p_mann_whitney(5, 7) == pytest.approx(p)


def test_holm_floor_is_statsmodels_holm_of_a_family_at_its_smallest_p() -> None:
    p_min = smallest_p_signed_rank(10)
    assert holm_floor(p_min, 16) == pytest.approx(min(st.holm([p_min] * 16)))


def test_sixteen_combinations_need_ten_seeds_to_decide() -> None:
    assert min_seeds(16) == 10
    assert not can_decide(5, 16).can_decide and can_decide(10, 16).can_decide
    assert can_decide(5, 16).smallest_holm_p == 1.0


def test_second_edition_generality_could_not_decide_and_the_third_can() -> None:
    assert not generality_design(budget_for("full", 2)).can_decide
    full = generality_design(budget_for("full", 3))
    assert full.can_decide and full.family_size == 16 and full.n == 10
    reduced = generality_design(budget_for("reduced", 3))  # pooled, named in the budget
    assert reduced.can_decide and reduced.family_size == 1 and reduced.n == 48


def test_superiority_power_matches_simulated_t_tests() -> None:
    rng = np.random.default_rng(11)
    n, effect, sd, m = 10, 1.0, 1.5, 4
    samples = rng.normal(effect, sd, (4000, n))
    p = stats.ttest_1samp(samples, 0.0, axis=1, alternative="greater").pvalue
    simulated = float(np.mean(p < st.ALPHA / m))
    assert superiority_power(effect, sd, n, family_size=m) == pytest.approx(simulated, abs=0.03)


def test_tost_power_is_a_close_lower_bound_of_simulated_tost() -> None:
    rng = np.random.default_rng(12)
    for truth, n in [(0.0, 10), (0.3, 20)]:
        samples = rng.normal(truth, 1.0, (3000, n))
        simulated = np.mean([tost(s, 1.0).p < st.ALPHA for s in samples])
        bound = tost_power(truth, 1.0, n, 1.0)
        assert bound <= simulated + 0.03
        assert bound == pytest.approx(simulated, abs=0.06)


def test_min_seeds_for_power_is_the_first_n_that_reaches_it() -> None:
    sd = seed_mean_sd(1.0, 3.0, 50)
    n = min_seeds_for_power(1.0, sd, 0.8, family_size=16)
    assert superiority_power(1.0, sd, n, 16) >= 0.8 > superiority_power(1.0, sd, n - 1, 16)


def test_seed_mean_sd_adds_the_episode_noise_of_a_mean() -> None:
    assert seed_mean_sd(0.0, 2.0, 4) == pytest.approx(1.0)
    assert seed_mean_sd(3.0, 4.0, 1) == pytest.approx(5.0)
