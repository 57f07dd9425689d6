"""Can a family of tests decide? Its size and power, known before the run.

Two questions, each answered from the plan alone:

1. **Can the family reach significance at all?** An exact rank test has a smallest p-value
   for its sample sizes (the signed-rank test 2^(1-n) two-sided, 2^-n one-sided, when every
   difference has the same sign; Mann-Whitney 2 / C(n_a + n_b, n_a)); Holm's first step
   multiplies the smallest p of a family of m tests by m, so no test of the family can come
   below ALPHA unless m x p_min < ALPHA (`can_decide`, `min_seeds`). The second edition's 16
   generality combinations at 5 seeds each could not (16 x 2^-4 = 1); at 10 they can (0.031).
2. **Would it, for a given effect?** The power of a one-sided paired t-test at level
   ALPHA / m (Bonferroni: Holm's first step, so a lower bound on Holm's power), from
   statsmodels' `TTestPower`; of TOST within +-margin (two noncentral t tails; `tost_power`);
   and the seeds needed for a power (`min_seeds_for_power`). A seed's value is a mean over
   episodes, so its standard deviation combines the seed-to-seed spread and the episode
   noise of both organisers (`seed_mean_sd`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

from scipy import stats
from statsmodels.stats.power import TTestPower

from core.study.budgets import Budget
from core.study.plan import generality_combinations
from core.study.statistics import ALPHA

Alternative = Literal["two-sided", "one-sided"]
RankTest = Literal["signed-rank", "mann-whitney"]
MAX_SEEDS = 10_000


def smallest_p_signed_rank(n: int, alternative: Alternative = "two-sided") -> float:
    """The smallest p the exact Wilcoxon signed-rank test can give with n differences."""
    if n < 1:
        raise ValueError(f"n={n!r}: a signed-rank test needs at least one difference")
    return float(2.0 ** (1 - n) if alternative == "two-sided" else 2.0**-n)


def smallest_p_mann_whitney(n_a: int, n_b: int, alternative: Alternative = "two-sided") -> float:
    """The smallest p the exact Mann-Whitney U test can give with samples of n_a and n_b."""
    if min(n_a, n_b) < 1:
        raise ValueError("a Mann-Whitney test needs a value in each sample")
    one = 1.0 / math.comb(n_a + n_b, n_a)
    return min(1.0, 2 * one if alternative == "two-sided" else one)


def holm_floor(smallest_p: float, family_size: int) -> float:
    """The smallest Holm-adjusted p any test of a family of `family_size` can reach."""
    if family_size < 1:
        raise ValueError(f"family_size={family_size!r}: a family has at least one test")
    return min(1.0, family_size * smallest_p)


@dataclass(frozen=True)
class FamilyDesign:
    """Whether a family of exact rank tests can reach significance with its sample sizes."""

    test: str
    n: int
    family_size: int
    alternative: str
    smallest_p: float
    smallest_holm_p: float
    can_decide: bool
    min_n: int  # the smallest n (seeds per test) with which it could

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def min_seeds(
    family_size: int, alpha: float = ALPHA, alternative: Alternative = "two-sided"
) -> int:
    """The fewest differences per signed-rank test for which Holm over the family can reach
    alpha (all differences of one sign)."""
    for n in range(1, MAX_SEEDS):
        if holm_floor(smallest_p_signed_rank(n, alternative), family_size) < alpha:
            return n
    raise ValueError(f"no n below {MAX_SEEDS} reaches alpha={alpha} over {family_size} tests")


def can_decide(
    n: int,
    family_size: int,
    test: RankTest = "signed-rank",
    n_b: int | None = None,
    alpha: float = ALPHA,
    alternative: Alternative = "two-sided",
) -> FamilyDesign:
    """Can a family of `family_size` exact rank tests, n per test (and n_b for Mann-Whitney's
    second sample, n if not given), reach alpha after Holm?"""
    if test == "signed-rank":
        p_min = smallest_p_signed_rank(n, alternative)
        need = min_seeds(family_size, alpha, alternative)
    elif test == "mann-whitney":
        p_min = smallest_p_mann_whitney(n, n if n_b is None else n_b, alternative)
        need = next(
            k
            for k in range(1, MAX_SEEDS)
            if holm_floor(smallest_p_mann_whitney(k, k, alternative), family_size) < alpha
        )
    else:
        raise ValueError(f"test={test!r}: pick 'signed-rank' or 'mann-whitney'")
    floor = holm_floor(p_min, family_size)
    return FamilyDesign(test, n, family_size, alternative, p_min, floor, floor < alpha, need)


def seed_mean_sd(seed_sd: float, episode_sd: float, episodes: int) -> float:
    """Standard deviation of one seed's paired difference, a mean over `episodes` episodes:
    the seed-to-seed spread and the per-episode noise of the difference (both organisers')."""
    if episodes < 1:
        raise ValueError(f"episodes={episodes!r}: at least one")
    return math.sqrt(seed_sd**2 + episode_sd**2 / episodes)


def superiority_power(
    effect: float, sd: float, n: int, family_size: int = 1, alpha: float = ALPHA
) -> float:
    """Power of a one-sided paired t-test of a mean difference `effect` (sd of the per-seed
    differences `sd`) at alpha / family_size, with n seeds."""
    if sd <= 0 or n < 2:
        raise ValueError("power needs sd > 0 and at least two seeds")
    return float(
        TTestPower().power(
            effect_size=effect / sd, nobs=n, alpha=alpha / family_size, alternative="larger"
        )
    )


def tost_power(
    true_difference: float, sd: float, n: int, margin: float, alpha: float = ALPHA
) -> float:
    """Power of TOST within +-margin on n paired differences of mean `true_difference` and sd
    `sd`: P(both one-sided t-tests reject) >= P(first) + P(second) - 1, from the two
    noncentral-t tails (a lower bound, tight when the power is high; 0 where it is vacuous)."""
    if sd <= 0 or n < 2 or margin <= 0:
        raise ValueError("TOST power needs sd > 0, at least two seeds and a positive margin")
    df = n - 1
    se = sd / math.sqrt(n)
    critical = float(stats.t.ppf(1 - alpha, df))
    above = stats.nct.sf(critical, df, (true_difference + margin) / se)  # mean > -margin
    below = stats.nct.cdf(-critical, df, (true_difference - margin) / se)  # mean < +margin
    return float(max(0.0, above + below - 1.0))


def min_seeds_for_power(
    effect: float, sd: float, power: float = 0.8, family_size: int = 1, alpha: float = ALPHA
) -> int:
    """The fewest seeds at which `superiority_power` reaches `power`."""
    if not 0 < power < 1:
        raise ValueError(f"power={power!r}: pick a value in (0, 1)")
    if effect <= 0:
        raise ValueError("superiority needs a positive effect")
    for n in range(2, MAX_SEEDS):
        if superiority_power(effect, sd, n, family_size, alpha) >= power:
            return n
    raise ValueError(f"no n below {MAX_SEEDS} reaches power {power}")


def generality_design(budget: Budget) -> FamilyDesign:
    """The generality study's family of tests (evolved against its combination's re-tuned
    baseline) as the budget names it before the run: "per-combination", one signed-rank test
    per combination over its seeds, Holm over all of them; or "pooled", one signed-rank test
    over every run's paired difference from its combination's baseline."""
    combinations = len(generality_combinations())
    seeds = len(budget.generality_seeds)
    if budget.generality_family == "pooled":
        return can_decide(combinations * seeds, 1)
    return can_decide(seeds, combinations)
