"""How much of the headroom to the oracle organiser the evolved organisers close (issue 23).

On one arm (a behaviour set and an environment) three organisers meet the same episodes: the
oracle (one organiser, `core.study.oracle`), the evolved ones (one per seed) and the re-tuned
hand-coded one. The headroom is oracle - hand-coded; the evolved organisers close the fraction

    closed = (evolved - hand-coded) / (oracle - hand-coded)

of it (means over seeds and episodes; 0: no better than the designer, 1: as good as the
oracle, negative: below the designer). Its interval is the crossed two-level bootstrap of
`core.study.paired` (seeds resampled, then one set of episodes shared by every resampled seed
and by the two single organisers, since all three met the same episodes), so it carries the
seed-to-seed variance and each organiser's episode variance, the oracle's and the baseline's
included. A resample whose headroom is not positive has no fraction and is left out (counted).

The oracle is a greedy look-ahead, not a proof of a bound (docs/MODEL.md sect. 13), so
"closed" is relative to that reference: a stronger oracle can only lower it.

`gap_sources` splits the quartet's gap to the oracle into search, environment and function
class, from the arms' numbers (its docstring).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from core.study.paired import paired_bootstrap
from core.study.statistics import RESAMPLES, holm

#: The target the issue names: the evolved organisers close at least half the gap.
HALF = 0.5
_CHUNK = 1000


@dataclass(frozen=True)
class GapClosed:
    """The fraction of the headroom closed, and the headroom, with bootstrap inference."""

    oracle: float  # mean over episodes
    evolved: float  # mean over seeds and episodes
    hand_coded: float
    headroom_m: float  # oracle - hand-coded
    headroom_low: float  # 95 % percentile interval
    headroom_high: float
    remaining_m: float  # oracle - evolved: what the evolved organisers leave
    closed: float | None  # (evolved - hand) / headroom; None without headroom
    low: float | None  # 95 % percentile interval of `closed`
    high: float | None
    p_positive: float | None  # one-sided bootstrap p of H0: closed <= 0
    p_at_least_half: float | None  # one-sided bootstrap p of H0: closed <= HALF
    resamples: int
    resamples_without_headroom: int  # left out of the fraction's interval and p-values
    seeds: int
    episodes: int
    scheme: str = "crossed"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _matrix(evolved: Any, episodes: int) -> np.ndarray:
    x = np.asarray(evolved, dtype=np.float64)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != episodes or x.shape[0] == 0:
        raise ValueError(
            f"evolved must be seeds x episodes with {episodes} episodes (those of the oracle "
            f"and the hand-coded organiser), got shape {x.shape}: score all three on the same "
            "episodes"
        )
    return x


def _p_at_most(draws: np.ndarray, value: float) -> float | None:
    """One-sided bootstrap p of H0 'closed <= value' (draws at or below it, plus one)."""
    if draws.size == 0:
        return None
    return float((1 + np.count_nonzero(draws <= value)) / (draws.size + 1))


def gap_closed(
    evolved: Any,
    hand_coded: Any,
    oracle: Any,
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
) -> GapClosed:
    """evolved (seeds x episodes), hand_coded and oracle (episodes): see the module docstring."""
    h = np.asarray(hand_coded, dtype=np.float64)
    o = np.asarray(oracle, dtype=np.float64)
    if h.ndim != 1 or o.shape != h.shape or h.size == 0:
        raise ValueError(
            f"hand_coded {h.shape} and oracle {o.shape} must each hold one value per episode"
        )
    e = _matrix(evolved, h.size)
    if not (np.isfinite(e).all() and np.isfinite(h).all() and np.isfinite(o).all()):
        raise ValueError("evolved, hand_coded and oracle must be finite")
    n_s, n_e = e.shape
    draws_e, draws_h, draws_o = (np.empty(resamples) for _ in range(3))
    for start in range(0, resamples, _CHUNK):
        r = min(_CHUNK, resamples - start)
        seeds = rng.integers(n_s, size=(r, n_s))
        episodes = rng.integers(n_e, size=(r, n_e))
        part = slice(start, start + r)
        draws_e[part] = e[seeds[:, :, None], episodes[:, None, :]].mean(axis=(1, 2))
        draws_h[part] = h[episodes].mean(axis=1)
        draws_o[part] = o[episodes].mean(axis=1)
    headroom = draws_o - draws_h
    ok = headroom > 0
    fractions = (draws_e[ok] - draws_h[ok]) / headroom[ok]
    mean_e, mean_h, mean_o = float(e.mean()), float(h.mean()), float(o.mean())
    gap = mean_o - mean_h
    h_low, h_high = np.quantile(headroom, [0.025, 0.975])
    low, high = np.quantile(fractions, [0.025, 0.975]) if fractions.size else (None, None)
    return GapClosed(
        oracle=mean_o,
        evolved=mean_e,
        hand_coded=mean_h,
        headroom_m=gap,
        headroom_low=float(h_low),
        headroom_high=float(h_high),
        remaining_m=mean_o - mean_e,
        closed=(mean_e - mean_h) / gap if gap > 0 else None,
        low=None if low is None else float(low),
        high=None if high is None else float(high),
        p_positive=_p_at_most(fractions, 0.0),
        p_at_least_half=_p_at_most(fractions, HALF),
        resamples=resamples,
        resamples_without_headroom=int(np.count_nonzero(~ok)),
        seeds=n_s,
        episodes=n_e,
    )


#: Where the quartet's gap to the oracle lies: the components of `gap_sources`, in order.
SOURCES = ("search", "environment", "function_class")


def gap_sources(
    evolved: Any,
    hand_coded: Any,
    oracle: Any,
    hand_coded_static: Any,
    oracle_static: Any,
    rngs: Mapping[str, np.random.Generator],
    hand_coded_avoiding: Any = None,
    oracle_avoiding: Any = None,
) -> dict[str, Any]:
    """The quartet's gap oracle - evolved split into three parts that sum to it exactly:

    - search = hand-coded - evolved: the re-tuned rule is a chromosome of the evolved
      organisers' own layout (`core.study.rule_family.family_chromosome`), so the function
      class holds it and what the evolved organisers fall short of it, the search (with its
      budget and its selection) did not find;
    - environment = headroom - headroom without moving obstacles: what the moving obstacles
      add to the headroom (oracle - hand-coded), on the same episodes;
    - function class = the headroom without moving obstacles: what a reactive rule of these
      sensors and behaviours misses against the look-ahead where nothing moves. The rule was
      re-tuned with moving obstacles, so this part is an upper estimate and the environment's
      a lower one.

    With the arm whose obstacles avoid robots, `blindness` = headroom - headroom there: the
    part of the headroom the obstacles' blindness to the robot accounts for (not a fourth
    term of the sum). Arrays: `evolved` seeds x episodes, the others one value per episode,
    every arm on the same episodes. Each part: the crossed paired bootstrap of
    `core.study.paired` (two-sided p), Holm across the parts; `rngs` names one generator per
    part ("search", "environment", "function_class", "blindness").
    """
    e = _matrix(evolved, np.asarray(hand_coded).size)
    h, o = (np.asarray(x, dtype=np.float64) for x in (hand_coded, oracle))
    h_s, o_s = (np.asarray(x, dtype=np.float64) for x in (hand_coded_static, oracle_static))
    pairs: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "search": (np.broadcast_to(h, e.shape), e),
        "environment": ((o - h)[None, :], o_s - h_s),
        "function_class": (o_s[None, :], h_s),
    }
    if hand_coded_avoiding is not None and oracle_avoiding is not None:
        h_a, o_a = (np.asarray(x, dtype=np.float64) for x in (hand_coded_avoiding, oracle_avoiding))
        pairs["blindness"] = ((o - h)[None, :], o_a - h_a)
    parts = {name: paired_bootstrap(a, b, rngs[name]).to_json() for name, (a, b) in pairs.items()}
    for part, p in zip(
        parts.values(), holm([x["p_two_sided"] for x in parts.values()]), strict=True
    ):
        part["p_holm"] = p
    return {
        "gap_m": float(o.mean() - e.mean()),
        "parts": parts,
        "sum_of_parts": list(SOURCES),
        "test": "crossed paired bootstrap (core/study/paired.py), two-sided; Holm across the parts",
    }
