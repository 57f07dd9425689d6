"""Which evolved organiser a run reports: chosen on selection environments, not by luck.

A run's best stored individual is the single luckiest of many noisy evaluations (each
generation meets one environment), so its training fitness overstates it: the winner's curse.
The study instead takes k candidates (the stored best and the fittest distinct chromosomes of
the last generations), re-evaluates each on the same fresh *selection* environments
(`core.study.environments`, never validation ones), and reports the one that scores best there.
Validation then measures it on held-out environments, as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.spec import ExperimentSpec
from core.study.validation import validate


@dataclass(frozen=True)
class Candidate:
    """One stored individual considered for reporting."""

    generation: int
    index: int
    training_fitness: float  # as stored: one evaluation on its generation's environment


@dataclass(frozen=True)
class Selection:
    candidates: tuple[Candidate, ...]
    scores: np.ndarray  # (M,) the run's fitness measure, mean over the selection episodes
    chosen: int  # index into candidates: the highest score, the earliest on a tie
    episodes: int
    measure: str  # the run's fitness measure the scores use: "sum" (I) or "min" (II)

    def describe(self) -> dict[str, Any]:
        return {
            "measure": self.measure,
            "k": len(self.candidates),
            "episodes": self.episodes,
            "chosen": self.chosen,
            "chosen_generation": self.candidates[self.chosen].generation,
            "chosen_index": self.candidates[self.chosen].index,
            "chosen_is_stored_best": self.chosen == 0,
            "candidates": [
                {
                    "generation": c.generation,
                    "index": c.index,
                    "training_fitness": c.training_fitness,
                    "selection_score": float(s),
                }
                for c, s in zip(self.candidates, self.scores, strict=True)
            ],
        }


def measure_scores(
    spec: ExperimentSpec, chromosomes: np.ndarray, seeds: Sequence[int]
) -> np.ndarray:
    """(B,) the spec's fitness measure (sum or min over copies), mean over the episodes."""
    v = validate(spec, chromosomes, list(seeds))
    return v.measure_ii if spec.evaluation.fitness_measure == "min" else v.measure_i


def select(
    spec: ExperimentSpec,
    chromosomes: np.ndarray,
    candidates: Sequence[Candidate],
    seeds: Sequence[int],
) -> Selection:
    """Score every candidate on the same selection episodes; the best wins (ties: earliest)."""
    genes = np.atleast_2d(np.asarray(chromosomes, dtype=np.float64))
    if genes.shape[0] != len(candidates) or not len(candidates):
        raise ValueError(f"{genes.shape[0]} chromosomes for {len(candidates)} candidates")
    scores = measure_scores(spec, genes, seeds)
    measure = spec.evaluation.fitness_measure
    return Selection(tuple(candidates), scores, int(np.argmax(scores)), len(seeds), measure)


def ranked_rows(
    rows: Sequence[tuple[int, int, float | None]],
) -> list[tuple[int, int, float]]:
    """(generation, index, fitness) rows, fittest first; later generations first on ties,
    then lower indices. Rows without a fitness are dropped."""
    kept = [(g, i, float(f)) for g, i, f in rows if f is not None and np.isfinite(f)]
    return sorted(kept, key=lambda r: (-r[2], -r[0], r[1]))


def distinct(chromosomes: Sequence[np.ndarray]) -> list[int]:
    """Positions of the first occurrence of each distinct chromosome (elites repeat)."""
    seen: set[bytes] = set()
    keep = []
    for k, c in enumerate(chromosomes):
        key = np.ascontiguousarray(c, dtype="<f8").tobytes()
        if key not in seen:
            seen.add(key)
            keep.append(k)
    return keep
