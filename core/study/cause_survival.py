"""Survival by cause of death: two groups of robots compared cause by cause, as plain data.

For each cause (`core.study.deaths.CAUSES`) the cause-specific survival of a group is its
Kaplan-Meier curve with every other ending censored (`core.study.survival.lives_summary`
records it as `survival_by_cause`); the groups' cause-specific hazards are compared by the
log-rank test on those censored data, Holm across the causes tested. Because a robot that
does not die lives to the episode's end, nothing is censored before the horizon except by a
competing cause, so the cumulative incidence of a cause at the horizon (the Aalen-Johansen
estimate) is simply the share of robots that cause killed: its difference between the groups,
with Newcombe's hybrid score interval (his method 10, from Wilson's intervals), is the effect
size. Each robot copy is one observation, as in `core.study.survival.compare`.

The restricted mean survival time (RMST, the area under the all-cause curve up to the horizon)
is, for the same reason, the mean time alive; `rmst_difference` gives the difference between
two groups with a seeded percentile bootstrap over robots.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from core.study.deaths import CAUSES, Lives
from core.study.statistics import ALPHA, RESAMPLES, holm

Z = float(stats.norm.ppf(1 - ALPHA / 2))


def wilson(k: int, n: int, z: float = Z) -> tuple[float, float]:
    """Wilson's score interval of the proportion k / n."""
    if n <= 0:
        raise ValueError(f"a proportion needs n > 0 observations, got n={n}")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def newcombe(k_a: int, n_a: int, k_b: int, n_b: int, z: float = Z) -> tuple[float, float]:
    """Newcombe's hybrid score interval (method 10) of the difference k_a/n_a - k_b/n_b."""
    p_a, p_b = k_a / n_a, k_b / n_b
    (l_a, u_a), (l_b, u_b) = wilson(k_a, n_a, z), wilson(k_b, n_b, z)
    d = p_a - p_b
    low = d - math.sqrt((p_a - l_a) ** 2 + (u_b - p_b) ** 2)
    high = d + math.sqrt((u_a - p_a) ** 2 + (p_b - l_b) ** 2)
    return low, high


def _censored(time_s: np.ndarray, event: np.ndarray) -> stats.CensoredData:
    return stats.CensoredData(uncensored=time_s[event], right=time_s[~event])


def _cause_record(a: Lives, b: Lives, cause: str) -> dict[str, Any]:
    event_a = np.array([c == cause for c in a.cause])
    event_b = np.array([c == cause for c in b.cause])
    k_a, k_b = int(event_a.sum()), int(event_b.sum())
    n_a, n_b = int(event_a.size), int(event_b.size)
    low, high = newcombe(k_a, n_a, k_b, n_b)
    record: dict[str, Any] = {
        "cause": cause,
        "killed": [k_a, k_b],
        "robots": [n_a, n_b],
        "share_killed": [k_a / n_a, k_b / n_b],
        "effect_name": "difference in the share this cause killed by the end, a - b",
        "effect": k_a / n_a - k_b / n_b,
        "low": low,
        "high": high,
        "interval": "95 % Newcombe hybrid score interval (method 10)",
    }
    if k_a + k_b == 0:
        return record | {"test": None, "statistic": None, "p": None,
                         "reason": "this cause killed no robot of either group"}  # fmt: skip
    result = stats.logrank(_censored(a.time_s, event_a), _censored(b.time_s, event_b))
    return record | {
        "test": "log-rank, other endings censored",
        "statistic": float(result.statistic),
        "p": float(result.pvalue),
    }


def compare_by_cause(a: Lives, b: Lives) -> list[dict[str, Any]]:
    """Group a against group b, one record per cause of `CAUSES` (module docstring); Holm
    across the causes that could be tested."""
    if a.horizon_s != b.horizon_s:
        raise ValueError(
            f"the groups' episodes last {a.horizon_s} s and {b.horizon_s} s: compare lives "
            "from episodes of the same length"
        )
    records = [_cause_record(a, b, cause) for cause in CAUSES]
    tested = [r for r in records if r["p"] is not None]
    for record, adjusted in zip(tested, holm([r["p"] for r in tested]), strict=True):
        record["p_holm"] = adjusted
        record["significant"] = adjusted < ALPHA
    return records


def rmst_difference(
    a: Lives, b: Lives, rng: np.random.Generator, resamples: int = RESAMPLES
) -> dict[str, float]:
    """RMST of a minus RMST of b (s) with its 95 % percentile bootstrap interval, robots
    resampled within each group (module docstring: the RMST is the mean time alive)."""
    t_a = np.minimum(np.asarray(a.time_s, dtype=np.float64), a.horizon_s)
    t_b = np.minimum(np.asarray(b.time_s, dtype=np.float64), b.horizon_s)
    draws = np.empty(resamples)
    chunk = 1000
    for start in range(0, resamples, chunk):
        r = min(chunk, resamples - start)
        mean_a = t_a[rng.integers(t_a.size, size=(r, t_a.size))].mean(axis=1)
        mean_b = t_b[rng.integers(t_b.size, size=(r, t_b.size))].mean(axis=1)
        draws[start : start + r] = mean_a - mean_b
    low, high = np.quantile(draws, [ALPHA / 2, 1 - ALPHA / 2])
    return {"estimate": float(t_a.mean() - t_b.mean()), "low": float(low), "high": float(high)}
