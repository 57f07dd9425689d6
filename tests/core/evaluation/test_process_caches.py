"""A process that serves many experiments in turn (a coordinator verifying a study of 50, a
worker taking their jobs) keeps what each needs: one compiled world for the specs that share
an arena, and every experiment's current trajectory, so nothing is built again per job."""

from __future__ import annotations

import numpy as np

from core.evaluation import evaluate as evaluation
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec

STUDY = 50  # experiments one coordinator serves in the study of docs/SCALING.md


def _specs(n: int) -> list[ExperimentSpec]:
    base = ExperimentSpec(evaluation={"copies": 2, "steps": 40})
    return [base.model_copy(update={"seed": seed}) for seed in range(1, n + 1)]


def test_specs_that_differ_only_in_their_seed_share_one_compiled_world() -> None:
    worlds = {id(evaluation.world_for(spec)) for spec in _specs(STUDY)}
    assert len(worlds) == 1
    spec = _specs(1)[0]
    smaller = spec.resolved_arena().model_copy(update={"width_m": 0.9, "height_m": 0.9})
    other = spec.model_copy(update={"arena": smaller})
    assert evaluation.world_for(other) is not evaluation.world_for(spec)
    assert evaluation.world_for(other).arena.arena == smaller


def test_every_experiment_of_a_study_keeps_its_trajectory_while_the_others_are_served() -> None:
    specs = _specs(STUDY)
    evaluation._trajectory.cache_clear()
    rows = np.zeros((1, genome_layout(specs[0].organiser).n_genes))
    for _ in range(2):  # a generation of each experiment, then the same generations verified
        for spec in specs:
            evaluation.evaluate(spec, rows, generation_seed=7 + spec.seed)
    info = evaluation._trajectory.cache_info()
    assert (info.misses, info.hits) == (STUDY, STUDY)
    assert evaluation.TRAJECTORIES_KEPT >= STUDY
