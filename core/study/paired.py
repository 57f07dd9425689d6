"""Tests that can decide (issue 23): equivalence, superiority, and a paired two-level bootstrap.

The study validates every organiser on the same episodes (common random numbers), the evolved
organisers of a configuration come from several seeds, and the hand-coded organiser is one
organiser whose validated value is itself a mean over those episodes (its episode standard
error was 0.52 m in the second edition's full study, not zero). So a comparison of evolved
against a baseline is a paired design over episodes and seeds:

- `paired_bootstrap(a, b)`: a (seeds x episodes) of the evolved organisers, b (episodes) of
  one baseline (or seeds x episodes of another sample of organisers), differences d = a - b per
  seed and episode, so each episode's baseline value is resampled with the evolved values on
  that episode. Two levels: resample seeds, then one set of episodes shared by all resampled
  seeds ("crossed", the default), or episodes drawn afresh within each resampled seed
  ("nested"). Its estimate is the mean of d; its intervals and one-sided p-values are the
  percentile bootstrap's, which carry both the seed-to-seed and the episode-to-episode
  variance (the baseline's included).
  Why crossed: with common random numbers every seed meets the same episodes, so the
  baseline's episode noise (and each episode's difficulty) is one draw shared by all seeds.
  Nested resampling averages that shared draw over independent resamples per seed and
  shrinks its variance by the number of seeds: on simulated data with a known truth its
  95 % interval covered it in 80 % of 100 data sets, the crossed one in 93 % (percentile
  intervals over 10 seeds are a little short;
  tests/core/study/test_paired.py). Nested is right where each seed has episodes of its own;
- `tost(d, margin)`: Schuirmann's two one-sided t-tests of equivalence within +-margin on
  per-seed paired differences (statsmodels' `ttost_paired` on the same data gives the same p);
- `superiority(d, margin)`: one-sided t-test and Wilcoxon signed-rank test that the mean
  (median) paired difference exceeds `margin` (0: plain superiority).

The equivalence margin is `EQUIVALENCE_MARGIN_M`, fixed here before any third-edition run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from scipy import stats

from core.study.statistics import ALPHA, RESAMPLES, Values, _sample

#: +-1 m of measure I. Reason: the hand-coded organiser's own episode standard error was
#: 0.52 m (second edition, full budget, 20 episodes), so a difference within 1 m is within
#: about two standard errors of measuring the baseline itself; it is also 6-7 % of the
#: quartet's 15-16 m and 2 % of the model's ~55 m ceiling after charging. A smaller
#: difference is not a finding about organisers. Stated before the third edition's runs.
EQUIVALENCE_MARGIN_M = 1.0

Scheme = Literal["nested", "crossed"]
#: Resamples are drawn in chunks of this many, so memory stays at chunk x seeds x episodes.
_CHUNK = 1000


@dataclass(frozen=True)
class PairedBootstrap:
    """Mean paired difference a - b over seeds and episodes, with its bootstrap inference."""

    estimate: float
    low: float  # 95 % two-sided percentile interval
    high: float
    low_90: float  # 90 % interval: equivalence at ALPHA holds iff it lies within +-margin
    high_90: float
    p_two_sided: float  # H0: mean difference = 0
    p_superiority: float  # H0: mean <= 0 against mean > 0
    p_equivalence: float  # TOST, H0: |mean| >= margin
    margin: float
    seeds: int
    episodes: int
    resamples: int
    scheme: str

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def equivalent(self) -> bool:
        return self.p_equivalence < ALPHA

    @property
    def superior(self) -> bool:
        return self.p_superiority < ALPHA


def _matrix(a: Any, b: Any) -> np.ndarray:
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.size == 0:
        raise ValueError(f"a must be seeds x episodes, got shape {x.shape}")
    if y.shape not in {(x.shape[1],), x.shape}:
        raise ValueError(
            f"b must hold one value per episode ({x.shape[1]},) or per seed and episode "
            f"{x.shape}, got {y.shape}: validate both on the same episodes"
        )
    d = x - y
    if not np.isfinite(d).all():
        raise ValueError("a and b must be finite")
    return d


def _p_at_least(draws: np.ndarray, value: float) -> float:
    """One-sided bootstrap p of H0 'mean <= value' (draws at or below it, plus one)."""
    return float((1 + np.count_nonzero(draws <= value)) / (draws.size + 1))


def _p_at_most(draws: np.ndarray, value: float) -> float:
    return float((1 + np.count_nonzero(draws >= value)) / (draws.size + 1))


def bootstrap_means(
    d: np.ndarray, rng: np.random.Generator, resamples: int, scheme: Scheme
) -> np.ndarray:
    """`resamples` two-level bootstrap means of d (seeds x episodes)."""
    n_s, n_e = d.shape
    out = np.empty(resamples)
    for start in range(0, resamples, _CHUNK):
        r = min(_CHUNK, resamples - start)
        seeds = rng.integers(n_s, size=(r, n_s))
        if scheme == "nested":
            episodes = rng.integers(n_e, size=(r, n_s, n_e))
        elif scheme == "crossed":
            episodes = np.broadcast_to(rng.integers(n_e, size=(r, 1, n_e)), (r, n_s, n_e))
        else:
            raise ValueError(f"scheme={scheme!r}: pick 'nested' or 'crossed'")
        out[start : start + r] = d[seeds[:, :, None], episodes].mean(axis=(1, 2))
    return out


def paired_bootstrap(
    a: Any,
    b: Any,
    rng: np.random.Generator,
    margin: float = EQUIVALENCE_MARGIN_M,
    resamples: int = RESAMPLES,
    scheme: Scheme = "crossed",
) -> PairedBootstrap:
    """a (seeds x episodes) against b on the same episodes: see the module docstring."""
    if margin <= 0:
        raise ValueError(f"margin={margin!r}: an equivalence margin must be positive")
    d = _matrix(a, b)
    draws = bootstrap_means(d, rng, resamples, scheme)
    low, high, low_90, high_90 = np.quantile(draws, [0.025, 0.975, 0.05, 0.95])
    p_sup, p_inf = _p_at_least(draws, 0.0), _p_at_most(draws, 0.0)
    return PairedBootstrap(
        estimate=float(d.mean()),
        low=float(low),
        high=float(high),
        low_90=float(low_90),
        high_90=float(high_90),
        p_two_sided=min(1.0, 2 * min(p_sup, p_inf)),
        p_superiority=p_sup,
        p_equivalence=max(_p_at_least(draws, -margin), _p_at_most(draws, margin)),
        margin=margin,
        seeds=int(d.shape[0]),
        episodes=int(d.shape[1]),
        resamples=resamples,
        scheme=scheme,
    )


@dataclass(frozen=True)
class Tost:
    """Schuirmann's TOST on paired differences: equivalent at ALPHA iff p < ALPHA."""

    mean: float
    margin: float
    p_lower: float  # H0: mean <= -margin
    p_upper: float  # H0: mean >= +margin
    p: float  # max of the two
    n: int
    df: int

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def tost(differences: Values, margin: float = EQUIVALENCE_MARGIN_M) -> Tost:
    """Two one-sided t-tests that the mean of `differences` lies within +-margin."""
    d = _sample(differences)
    if d.size < 2:
        raise ValueError("TOST needs at least two paired differences")
    if margin <= 0:
        raise ValueError(f"margin={margin!r}: an equivalence margin must be positive")
    lower = stats.ttest_1samp(d, -margin, alternative="greater")
    upper = stats.ttest_1samp(d, margin, alternative="less")
    p_lower, p_upper = float(lower.pvalue), float(upper.pvalue)
    return Tost(
        float(d.mean()), margin, p_lower, p_upper, max(p_lower, p_upper), d.size, d.size - 1
    )


@dataclass(frozen=True)
class Superiority:
    """One-sided tests that paired differences exceed `margin`."""

    margin: float
    mean: float
    median: float
    n: int
    t: float
    p_t: float  # one-sample t-test, H0: mean <= margin
    w_plus: float
    p_signed_rank: float  # Wilcoxon signed-rank, H0: median <= margin
    method: str  # the signed-rank test's: "exact" or "asymptotic"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def superiority(differences: Values, margin: float = 0.0) -> Superiority:
    """One-sided superiority of `differences` over `margin` (a t-test and a signed-rank test)."""
    d = _sample(differences)
    if d.size < 2:
        raise ValueError("a superiority test needs at least two paired differences")
    t = stats.ttest_1samp(d, margin, alternative="greater")
    shifted = d - margin
    nonzero = shifted[shifted != 0]
    if nonzero.size == 0:
        w_plus, p_w, method = 0.0, 1.0, "exact"
    else:
        exact = nonzero.size == d.size and np.unique(np.abs(nonzero)).size == nonzero.size
        method = "exact" if exact else "asymptotic"
        w = stats.wilcoxon(shifted, alternative="greater", method=method)
        ranks = stats.rankdata(np.abs(nonzero))
        w_plus, p_w = float(ranks[nonzero > 0].sum()), float(w.pvalue)
    return Superiority(
        margin=margin,
        mean=float(d.mean()),
        median=float(np.median(d)),
        n=int(d.size),
        t=float(t.statistic),
        p_t=float(t.pvalue),
        w_plus=w_plus,
        p_signed_rank=p_w,
        method=method,
    )
