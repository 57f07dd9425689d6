"""Statistics of the study report, pure functions of per-seed values (scipy.stats, statsmodels).

- `interval`: a percentile-bootstrap 95 % interval of a sample's mean (or median);
- `mann_whitney`: two independent samples (e.g. evolved under measure I against measure II),
  exact where there are no ties, a seeded permutation test where there are; effect sizes
  Vargha-Delaney A12 and Cliff's delta, and the difference of medians with its interval;
- `signed_rank`: a sample against one fixed value (a deterministic baseline such as the
  hand-coded organiser, validated on the same episodes): Wilcoxon's signed-rank test, exact for
  small n; effect size the matched-pairs rank-biserial correlation;
- `holm`: Holm's step-down correction across one table's p-values (statsmodels'
  ``multipletests(method="holm")``, with the heap frozen around the full garbage collection it
  runs on every call, which costs seconds in a process holding a large heap);
- `main_effects`: a 2^k factorial (the generality study) analysed by factor: per factor, the
  paired differences level 2 - level 1 over the settings of the other factors, their mean with
  its interval and a signed-rank test of them.

Every random draw comes from a Generator seeded through SeedSequence, so each result is a
function of its inputs and its seed.
"""

from __future__ import annotations

import gc
import itertools
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import stats
from statsmodels.stats.multitest import multipletests

CONFIDENCE = 0.95
RESAMPLES = 9999
ALPHA = 0.05


def rng_for(seed: int, name: str) -> np.random.Generator:
    """A Generator for one named test: independent of the order tests are computed in."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


@dataclass(frozen=True)
class Interval:
    """An estimate with its bootstrap interval (NaN bounds where a sample is too small)."""

    estimate: float
    low: float
    high: float

    def contains(self, value: float) -> bool:
        return bool(self.low <= value <= self.high)


@dataclass(frozen=True)
class Comparison:
    """One test of sample a against b (a sample, or one fixed value with n_b = 1)."""

    test: str  # "Mann-Whitney U" or "Wilcoxon signed-rank"
    method: str  # "exact", "permutation" or "asymptotic"
    statistic: float  # U of a (Mann-Whitney) or W+ (signed-rank)
    p: float  # two-sided
    n_a: int
    n_b: int
    effect_name: str
    effect: float  # in [-1, 1]: > 0 when a tends to be larger
    a12: float  # P(a > b) + P(a = b) / 2, in [0, 1]
    difference: Interval  # median(a) - median(b), bootstrap interval

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _sample(values: Sequence[float] | np.ndarray) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.size == 0 or not np.isfinite(array).all():
        raise ValueError(f"a sample must be a non-empty list of finite numbers, got {values!r}")
    return array


def _bootstrap(
    data: tuple[np.ndarray, ...],
    statistic: Callable[..., Any],
    estimate: float,
    rng: np.random.Generator,
) -> Interval:
    if min(d.size for d in data) < 2 or all(np.ptp(d) == 0 for d in data):
        # No spread to resample: the interval is the point itself (or undefined for n = 1).
        bound = estimate if min(d.size for d in data) >= 2 else float("nan")
        return Interval(estimate, bound, bound)
    result = stats.bootstrap(
        data,
        statistic,
        n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        rng=rng,
    )
    ci = result.confidence_interval
    return Interval(estimate, float(ci.low), float(ci.high))


def interval(
    values: Sequence[float], rng: np.random.Generator, statistic: str = "mean"
) -> Interval:
    """The sample's mean (or median) with its percentile-bootstrap 95 % interval."""
    x = _sample(values)
    fn = np.mean if statistic == "mean" else np.median
    return _bootstrap((x,), lambda a, axis: fn(a, axis=axis), float(fn(x)), rng)


Values = Sequence[float] | np.ndarray


def median_difference(a: Values, b: Values, rng: np.random.Generator) -> Interval:
    """median(a) - median(b) with its bootstrap interval (each sample resampled on its own)."""
    x, y = _sample(a), _sample(b)
    return _bootstrap(
        (x, y),
        lambda p, q, axis: np.median(p, axis=axis) - np.median(q, axis=axis),
        float(np.median(x) - np.median(y)),
        rng,
    )


def mann_whitney(a: Sequence[float], b: Sequence[float], rng: np.random.Generator) -> Comparison:
    """Two-sided Mann-Whitney U of independent samples a and b."""
    x, y = _sample(a), _sample(b)
    tied = np.unique(np.concatenate([x, y])).size < x.size + y.size
    method: Any
    if tied and min(x.size, y.size) < 2:
        # scipy's permutation test needs two values per sample; with one value and ties the
        # exact p is at least 2 / (n + 1), so p = 1 is conservative: it never claims a result.
        method, name = None, "untestable (one value and ties)"
    elif tied:
        method, name = stats.PermutationMethod(n_resamples=RESAMPLES, rng=rng), "permutation"
    else:
        method, name = "exact", "exact"
    if method is None:
        u, p = float(stats.mannwhitneyu(x, y, method="asymptotic").statistic), 1.0
    else:
        result = stats.mannwhitneyu(x, y, alternative="two-sided", method=method)
        u, p = float(result.statistic), float(result.pvalue)
    a12 = u / (x.size * y.size)
    return Comparison(
        test="Mann-Whitney U",
        method=name,
        statistic=u,
        p=min(1.0, p),
        n_a=int(x.size),
        n_b=int(y.size),
        effect_name="Cliff's delta",
        effect=2 * a12 - 1,
        a12=a12,
        difference=median_difference(x, y, rng),
    )


def signed_rank(a: Sequence[float], reference: float, rng: np.random.Generator) -> Comparison:
    """Two-sided Wilcoxon signed-rank test of a's differences from one fixed value."""
    x = _sample(a)
    d = x - reference
    nonzero = d[d != 0]
    if nonzero.size == 0:
        w_plus, p, method = 0.0, 1.0, "exact"
    else:
        ranks = stats.rankdata(np.abs(nonzero))
        w_plus = float(ranks[nonzero > 0].sum())
        exact = nonzero.size == d.size and np.unique(np.abs(nonzero)).size == nonzero.size
        method = "exact" if exact else "asymptotic"
        p = float(stats.wilcoxon(d, alternative="two-sided", method=method).pvalue)
    total = nonzero.size * (nonzero.size + 1) / 2
    effect = (2 * w_plus - total) / total if total else 0.0  # (W+ - W-) / (W+ + W-)
    a12 = float(np.mean(d > 0) + np.mean(d == 0) / 2)
    difference = _bootstrap(
        (d,), lambda p_, axis: np.median(p_, axis=axis), float(np.median(d)), rng
    )
    return Comparison(
        test="Wilcoxon signed-rank",
        method=method,
        statistic=w_plus,
        p=min(1.0, p),
        n_a=int(x.size),
        n_b=1,
        effect_name="rank-biserial r",
        effect=float(effect),
        a12=a12,
        difference=difference,
    )


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given (statsmodels' multipletests)."""
    if len(p_values) == 0:
        return []
    # statsmodels' Holm branch calls gc.collect() on every call: a full collection costs
    # seconds in a process with a large heap (a notebook, the test session). Frozen objects are
    # outside every generation, so that collection only visits what the call itself made.
    gc.freeze()
    try:
        adjusted = multipletests(list(p_values), alpha=ALPHA, method="holm")[1]
    finally:
        gc.unfreeze()
    return [float(p) for p in adjusted]


@dataclass(frozen=True)
class MainEffect:
    """Factor `factor` of a 2^k design: level 2 against level 1, paired on the other factors."""

    factor: int
    pairs: int
    mean_level_1: float
    mean_level_2: float
    effect: Interval  # mean over the pairs of (level 2 - level 1)
    test: Comparison  # signed-rank of the paired differences against 0

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def main_effects(
    cells: Mapping[tuple[int, ...], float], rng_of: Callable[[str], np.random.Generator]
) -> list[MainEffect]:
    """Main effects of a full 2^k factorial whose cells map levels (1 or 2 per factor) to a value.

    rng_of(name) gives each factor's Generator ("factor-1", ...).
    """
    if not cells:
        return []
    k = len(next(iter(cells)))
    expected = set(itertools.product((1, 2), repeat=k))
    if set(cells) != expected:
        raise ValueError(f"a 2^{k} factorial needs all {len(expected)} cells, got {sorted(cells)}")
    effects = []
    for f in range(k):
        low = [levels for levels in sorted(cells) if levels[f] == 1]
        diffs = [cells[(*lv[:f], 2, *lv[f + 1 :])] - cells[lv] for lv in low]
        rng = rng_of(f"factor-{f + 1}")
        effects.append(
            MainEffect(
                factor=f + 1,
                pairs=len(diffs),
                mean_level_1=float(np.mean([cells[lv] for lv in low])),
                mean_level_2=float(np.mean([cells[(*lv[:f], 2, *lv[f + 1 :])] for lv in low])),
                effect=interval(diffs, rng),
                test=signed_rank(diffs, 0.0, rng),
            )
        )
    return effects
