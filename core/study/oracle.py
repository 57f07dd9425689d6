"""The oracle organiser on the study's environments: the reference for what the behaviour
set can reach (docs/MODEL.md, "The oracle organiser").

`oracle_validation` scores the oracle exactly where `core.study.validation.validate` scores
evolved and hand-coded organisers (the same spec, the same episode seeds) and returns the
same `Validation` shape, one row, so the three can stand side by side. It is a greedy
look-ahead, not a proof of a bound: a longer horizon or a search over longer switching
sequences can only tighten it.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from core.evaluation.evaluate import EvaluationResult
from core.evaluation.oracle import OracleCost, oracle_evaluate
from core.spec import ExperimentSpec
from core.study.validation import Validation

#: The oracle's settings unless a caller says otherwise (docs/MODEL.md gives the reasons).
HORIZON_S = 0.5
EVERY = 5
CHARGE_BELOW = 0.5


@dataclass(frozen=True)
class OracleEpisodes:
    """The oracle's validation and what it cost, per episode."""

    validation: Validation
    costs: tuple[OracleCost, ...]
    wall_s: tuple[float, ...]  # wall-clock seconds per episode (all copies)

    @property
    def steps_per_decision(self) -> float:
        """Robot-steps simulated in look-aheads per decision, over all episodes."""
        simulated = sum(int(c.simulated.sum()) for c in self.costs)
        decisions = sum(int(c.decisions.sum()) for c in self.costs)
        return simulated / max(decisions, 1)


def oracle_episodes(
    spec: ExperimentSpec,
    seeds: list[int],
    horizon_s: float = HORIZON_S,
    every: int = EVERY,
    charge_below: float = CHARGE_BELOW,
    workers: int = 1,
) -> OracleEpisodes:
    """The oracle organiser of `spec`'s behaviour set in every episode of `seeds`, `workers`
    episodes at a time (threads: the compiled loop releases the GIL; each episode is a pure
    function of its seed, so the result does not depend on `workers`)."""
    if not seeds:
        raise ValueError("seeds is empty: give at least one episode seed")
    if workers < 1:
        raise ValueError(f"workers={workers} must be at least 1")

    def episode(seed: int) -> tuple[EvaluationResult, OracleCost, float]:
        start = time.perf_counter()
        result, cost = oracle_evaluate(spec, seed, horizon_s, every, charge_below)
        return result, cost, time.perf_counter() - start

    if workers == 1 or len(seeds) == 1:
        done = [episode(seed) for seed in seeds]
    else:
        with ThreadPoolExecutor(max_workers=min(workers, len(seeds))) as pool:
            done = list(pool.map(episode, seeds))
    results = [r for r, _, _ in done]
    costs = [c for _, c, _ in done]
    wall = [w for _, _, w in done]
    validation = Validation(
        copy_fitness=np.stack([r.copy_fitness for r in results], axis=1),
        termination=np.stack([r.termination for r in results], axis=1),
        behaviour_share=np.stack([r.behaviour_share for r in results], axis=1),
        behaviours=results[0].behaviours,
    )
    return OracleEpisodes(validation, tuple(costs), tuple(wall))


def oracle_validation(
    spec: ExperimentSpec,
    seeds: list[int],
    horizon_s: float = HORIZON_S,
    every: int = EVERY,
    charge_below: float = CHARGE_BELOW,
) -> Validation:
    """The oracle's `Validation` (one organiser) on the episodes `seeds`, as `validate`
    gives evolved and hand-coded organisers on the same seeds."""
    return oracle_episodes(spec, seeds, horizon_s, every, charge_below).validation
