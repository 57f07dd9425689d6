"""Survival curves and cause-of-death comparisons between organisers, as plain data.

`lives_summary` turns an organiser's (or a pooled group's) `core.study.deaths.Lives` into
JSON-able numbers: Kaplan-Meier survival (scipy.stats.ecdf, censored at the episode's end),
overall and per cause (the other causes censored), and counts of what the robots were doing
when killed, from which sector, and how long they had been warned. `compare` tests two groups:
survival by the log-rank test (scipy.stats.logrank; effect: the difference in restricted mean
survival time, with its bootstrap interval, `core.study.cause_survival.rmst_difference`), the
distributions of cause, behaviour, motion and sector at death by a permutation chi-square test
(effect: Cramer's V), the share of warned kills by Fisher's exact test (statistic: the odds
ratio; effect: the difference in shares), Holm-corrected across the family; survival cause by
cause is `core.study.cause_survival.compare_by_cause`. Each robot copy counts as one
observation; copies of one organiser share its rule and an episode's obstacles, so where a
group holds several organisers `per_organiser_survival` also tests their survival shares
against the other group's single value (Wilcoxon signed-rank), organisers as the unit.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

from core.study.cause_survival import rmst_difference
from core.study.deaths import CAUSES, MOTIONS, SECTORS, WARNING_WINDOW_S, Death, Lives
from core.study.statistics import holm, rng_for

PERMUTATIONS = 9999
WARNED = f"warned within {WARNING_WINDOW_S:g} s"
ALPHA = 0.05


def pooled(lives: Sequence[Lives]) -> Lives:
    """Several organisers' lives as one group (their robots side by side)."""
    return Lives(
        time_s=np.concatenate([x.time_s for x in lives]),
        died=np.concatenate([x.died for x in lives]),
        cause=tuple(c for x in lives for c in x.cause),
        copy_fitness=np.concatenate([x.copy_fitness for x in lives]),
        termination=np.concatenate([x.termination for x in lives]),
        deaths=tuple(d for x in lives for d in x.deaths),
        horizon_s=lives[0].horizon_s,
    )


def _censored(time_s: np.ndarray, event: np.ndarray) -> stats.CensoredData:
    return stats.CensoredData(uncensored=time_s[event], right=time_s[~event])


def kaplan_meier(time_s: np.ndarray, event: np.ndarray, horizon_s: float) -> dict[str, Any]:
    """Kaplan-Meier survival (censoring where `event` is False): the curve at its event
    times, its value at the horizon, its median (None if it stays above one half) and the
    restricted mean survival time up to the horizon (the area under the curve)."""
    times = np.unique(time_s[event])
    if times.size == 0:
        return {"time_s": [], "survival": [], "at_end": 1.0, "median_s": None,
                "rmst_s": horizon_s}  # fmt: skip
    survival = stats.ecdf(_censored(time_s, event)).sf.evaluate(times)
    edges = np.concatenate([[0.0], times, [horizon_s]])
    levels = np.concatenate([[1.0], survival])
    rmst = float(np.sum(levels * np.diff(np.minimum(edges, horizon_s))))
    below = np.flatnonzero(survival <= 0.5)
    return {
        "time_s": [float(t) for t in times],
        "survival": [float(p) for p in survival],
        "at_end": float(survival[-1]),
        "median_s": float(times[below[0]]) if below.size else None,
        "rmst_s": rmst,
    }


def _counts(values: Sequence[str], names: Sequence[str]) -> dict[str, int]:
    counted = Counter(values)
    return {name: int(counted.get(name, 0)) for name in names}


def _collisions(lives: Lives) -> list[Death]:
    return [d for d in lives.deaths if d.cause != "battery"]


def lives_summary(lives: Lives, behaviours: Sequence[str]) -> dict[str, Any]:
    """One group's deaths as plain data."""
    hits = _collisions(lives)
    warned = [d.warning_s for d in hits if d.warning_s is not None]
    robots = int(lives.time_s.size)
    died = int(lives.died.sum())
    return {
        "robots": robots,
        "deaths": died,
        "collisions": len(hits),
        "survival": kaplan_meier(lives.time_s, lives.died, lives.horizon_s),
        "survival_by_cause": {
            cause: kaplan_meier(
                lives.time_s, np.array([c == cause for c in lives.cause]), lives.horizon_s
            )
            for cause in CAUSES
        },
        "cause": _counts([d.cause for d in lives.deaths], CAUSES),
        "behaviour": _counts([d.behaviour for d in hits], behaviours),
        "motion": _counts([d.motion for d in hits], MOTIONS),
        "sector": _counts([d.sector or "" for d in hits], SECTORS),
        "sector_by_cause": {
            cause: _counts([d.sector or "" for d in hits if d.cause == cause], SECTORS)
            for cause in CAUSES[:3]
        },
        "behaviour_motion": [
            {"behaviour": b, "motion": m, "count": n}
            for (b, m), n in sorted(Counter((d.behaviour, d.motion) for d in hits).items())
        ],
        "warned": sum(bool(d.warned) for d in hits),
        "warned_share": sum(bool(d.warned) for d in hits) / len(hits) if hits else None,
        "warning_s": {
            "median": float(np.median(warned)) if warned else None,
            "quartiles": [float(q) for q in np.quantile(warned, [0.25, 0.75])] if warned else None,
        },
    }


def lives_record(lives: Lives) -> dict[str, Any]:
    """Each copy's end (episode-major, copies within): when (s) and how ("survived" or one
    of CAUSES), and the share that survived."""
    return {
        "end_s": [float(t) for t in lives.time_s],
        "cause": list(lives.cause),
        "survival": float((~lives.died).mean()),
    }


def _untestable(name: str, reason: str) -> dict[str, Any]:
    return {"what": name, "test": None, "statistic": None, "p": None, "reason": reason}


def _contingency(
    name: str, a: dict[str, int], b: dict[str, int], rng: np.random.Generator
) -> dict[str, Any]:
    """Permutation chi-square test of two count rows over the categories either uses."""
    used = [k for k in a if a[k] + b.get(k, 0) > 0]
    table = np.array([[a[k] for k in used], [b.get(k, 0) for k in used]])
    if len(used) < 2 or (table.sum(axis=1) == 0).any():
        return _untestable(name, "fewer than two categories or a group without any")
    method = stats.PermutationMethod(n_resamples=PERMUTATIONS, rng=rng)
    result = stats.chi2_contingency(table, correction=False, method=method)
    return {
        "what": name,
        "test": f"chi-square, permutation ({PERMUTATIONS} resamples, seeded)",
        "categories": used,
        "table": table.tolist(),
        "statistic": float(result.statistic),
        "p": float(result.pvalue),
        "effect_name": "Cramer's V",
        "effect": float(stats.contingency.association(table, method="cramer")),
    }


def compare(a: Lives, b: Lives, behaviours: Sequence[str], seed: int) -> list[dict[str, Any]]:
    """Group a against group b: survival, then the distributions at death, Holm across them."""
    rng = np.random.default_rng(seed)
    records: list[dict[str, Any]] = []
    times = np.concatenate([a.time_s, b.time_s])
    if not (a.died.any() or b.died.any()):
        records.append(_untestable("survival", "no robot of either group died"))
    elif np.unique(times).size < 2:
        records.append(_untestable("survival", "every robot ended at the same time"))
    else:
        result = stats.logrank(_censored(a.time_s, a.died), _censored(b.time_s, b.died))
        km_a = kaplan_meier(a.time_s, a.died, a.horizon_s)
        km_b = kaplan_meier(b.time_s, b.died, b.horizon_s)
        records.append({
            "what": "survival",
            "test": "log-rank",
            "statistic": float(result.statistic),
            "p": float(result.pvalue),
            "effect_name": "difference in restricted mean survival time (s)",  # a - b
            "effect": km_a["rmst_s"] - km_b["rmst_s"],
            "effect_interval": rmst_difference(a, b, rng_for(seed, "rmst difference")),
            "survival_at_end": [km_a["at_end"], km_b["at_end"]],
        })  # fmt: skip
    sa, sb = lives_summary(a, behaviours), lives_summary(b, behaviours)
    for key in ("cause", "behaviour", "motion", "sector"):
        records.append(_contingency(f"{key} at death", sa[key], sb[key], rng))
    hits_a, hits_b = sa["collisions"], sb["collisions"]
    table = [[sa["warned"], hits_a - sa["warned"]], [sb["warned"], hits_b - sb["warned"]]]
    if not (hits_a and hits_b):
        records.append(_untestable(WARNED, "a group without collisions"))
    elif min(table[0][0] + table[1][0], table[0][1] + table[1][1]) == 0:
        records.append(_untestable(WARNED, "all collisions of both groups alike"))
    else:
        result = stats.fisher_exact(table)
        odds = float(result.statistic)
        records.append({
            "what": WARNED,
            "test": "Fisher exact",
            "table": table,
            "statistic": odds if np.isfinite(odds) else None,  # the odds ratio; None: infinite
            "p": float(result.pvalue),
            "effect_name": "difference in the share warned, a - b",
            "effect": sa["warned"] / hits_a - sb["warned"] / hits_b,
        })  # fmt: skip
    tested = [r for r in records if r["p"] is not None]
    for record, adjusted in zip(tested, holm([r["p"] for r in tested]), strict=True):
        record["p_holm"] = adjusted
        record["significant"] = adjusted < ALPHA
    return records


def signed_rank_against(values: Sequence[float], reference: float) -> dict[str, Any]:
    """Two-sided Wilcoxon signed-rank test of values' differences from one fixed value
    (organisers the unit), with the rank-biserial r (positive: values above the reference)."""
    d = np.asarray(values, dtype=np.float64) - reference
    out: dict[str, Any] = {"values": [float(v) for v in values], "reference": float(reference)}
    nonzero = d[d != 0]
    if nonzero.size == 0:
        return out | {"test": None, "statistic": None, "p": None, "reason": "no difference"}
    result = stats.wilcoxon(d, zero_method="wilcox")
    ranks = stats.rankdata(np.abs(nonzero))
    plus, total = float(ranks[nonzero > 0].sum()), float(ranks.sum())
    return out | {
        "test": "Wilcoxon signed-rank",
        "n": int(d.size),
        "statistic": float(result.statistic),
        "p": float(result.pvalue),
        "effect_name": "rank-biserial r",
        "effect": (2 * plus - total) / total,
        "median_difference": float(np.median(d)),
    }


def per_organiser_survival(organisers: Sequence[Lives], reference: Lives) -> dict[str, Any]:
    """The survival share of each organiser of a group against one reference organiser's
    (`signed_rank_against`)."""
    shares = [float((~x.died).mean()) for x in organisers]
    return signed_rank_against(shares, float((~reference.died).mean()))
