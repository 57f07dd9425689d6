"""Validation: organisers evaluated on fresh environments that no evolution ever saw (the
third edition: the broader validation, `validation_environments`).

Each episode is one call of `core.evaluation.evaluate` with a validation seed
(`core.rng.validation_seed`), so a validated organiser meets new moving-obstacle noise with
exactly the code that evolved it. All organisers of a study share the same episodes (common
random numbers), which makes their comparison fairer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from core.evaluation.evaluate import evaluate
from core.rng import validation_seed
from core.sim.arena import Arena
from core.sim.env import RUNNING
from core.spec import ExperimentSpec
from core.study.environments import STUDY_SEED, broad_validation_seeds


@dataclass(frozen=True)
class Validation:
    """Per organiser b, episode k and copy c."""

    copy_fitness: np.ndarray  # (B, K, N_e) metres travelled in the task behaviour
    termination: np.ndarray  # (B, K, N_e) int8 codes, RUNNING = survived to the end
    behaviour_share: np.ndarray  # (B, K, n_available)
    behaviours: tuple[str, ...]

    @property
    def measure_i(self) -> np.ndarray:
        """(B,) fitness measure I (sum over copies, eq. 10), mean over episodes."""
        return np.asarray(self.copy_fitness.sum(axis=2).mean(axis=1))

    @property
    def measure_ii(self) -> np.ndarray:
        """(B,) fitness measure II (minimum over copies, eq. 11), mean over episodes."""
        return np.asarray(self.copy_fitness.min(axis=2).mean(axis=1))

    @property
    def survival(self) -> np.ndarray:
        """(B,) share of robots that ran to the end of their evaluation."""
        return np.asarray((self.termination == RUNNING).mean(axis=(1, 2)))

    def termination_share(self, code: int) -> np.ndarray:
        return np.asarray((self.termination == code).mean(axis=(1, 2)))

    @property
    def mean_share(self) -> np.ndarray:
        """(B, n_available) share of executed steps per behaviour, mean over episodes."""
        return np.asarray(self.behaviour_share.mean(axis=1))


def validation_seeds(study_seed: int, episodes: int) -> list[int]:
    return [validation_seed(study_seed, k) for k in range(episodes)]


def validate(spec: ExperimentSpec, chromosomes: np.ndarray, seeds: list[int]) -> Validation:
    """Evaluate chromosomes (B, n_genes) under `spec` in every episode of `seeds`."""
    genes = np.atleast_2d(np.asarray(chromosomes, dtype=np.float64))
    results = [evaluate(spec, genes, seed) for seed in seeds]
    return Validation(
        copy_fitness=np.stack([r.copy_fitness for r in results], axis=1),
        termination=np.stack([r.termination for r in results], axis=1),
        behaviour_share=np.stack([r.behaviour_share for r in results], axis=1),
        behaviours=results[0].behaviours,
    )


def broad_validation_spec(spec: ExperimentSpec, arena: Arena | None = None) -> ExperimentSpec:
    """`spec` for the broader validation (third edition): start poses drawn per episode from
    its seed (`evaluation.start_poses: drawn`), in `arena` if given (e.g. the held-out one,
    `core.sim.arena.held_out_arena`), else in the spec's own. Evaluate it on
    `core.study.environments.broad_validation_seeds`."""
    evaluation = spec.evaluation.model_copy(update={"start_poses": "drawn"})
    update: dict[str, object] = {"evaluation": evaluation}
    if arena is not None:
        update["arena"] = arena
    return ExperimentSpec.model_validate(spec.model_dump() | update)


@dataclass(frozen=True)
class ValidationEnvironments:
    """Where an edition validates: the first and second editions on the VAL stream in the
    runs' own spec; the third on the broader validation (its VBR stream, start poses drawn
    per episode: `broad_validation_spec`), for every number it reports."""

    seeds: list[int]
    broad: bool

    def spec(self, spec: ExperimentSpec) -> ExperimentSpec:
        return broad_validation_spec(spec) if self.broad else spec

    def describe(self) -> dict[str, Any]:
        if not self.broad:
            return {"stream": "validation", "episodes": len(self.seeds), "start_poses": "fixed"}
        return {
            "stream": "broad_validation",
            "episodes": len(self.seeds),
            "environments": "SeedSequence(2004, (VBR, k)), k < episodes: no earlier "
            "edition's validation, tuning, selection or training environment",
            "start_poses": "drawn per episode from its seed (evaluation.start_poses: drawn)",
            "held_out_arena": "deaths.arenas.held_out (the basic quartet's evolved and "
            "hand-coded organisers on the same episodes in the held-out arena)",
        }


def validation_environments(edition: int, episodes: int) -> ValidationEnvironments:
    """The episodes (and spec change) of every validation an edition reports."""
    if edition >= 3:
        return ValidationEnvironments(broad_validation_seeds(episodes), True)
    return ValidationEnvironments(validation_seeds(STUDY_SEED, episodes), False)
