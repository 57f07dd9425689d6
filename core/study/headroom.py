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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from core.study.statistics import RESAMPLES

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
