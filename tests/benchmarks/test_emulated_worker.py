"""The emulated worker of `benchmarks/emulated_scale.py` answers what the real simulator does,
after sleeping the real evaluation's time (no timing is judged: the sleep's length is
computed, not measured)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.emulated_worker import Emulated, Recorder, Reference, robot_steps
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec

SPEC = ExperimentSpec.model_validate({"seed": 3, "evaluation": {"copies": 2, "steps": 30}})


def test_an_emulated_evaluation_returns_the_real_simulators_results_bit_for_bit(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(0)
    chromosomes = rng.uniform(-1, 1, (6, genome_layout(SPEC.organiser).n_genes))
    recorder = Recorder(evaluate)
    real = recorder(SPEC, chromosomes, 17)
    recorder.save(tmp_path / "reference.npz")
    emulated = Emulated(Reference(tmp_path / "reference.npz"), 1e12, tmp_path / "log.jsonl")
    # Another batch split, another order: each row is looked up by its own chromosome.
    got = emulated(SPEC, chromosomes[::-1][:4], 17)
    for field in ("fitness", "copy_fitness", "termination", "termination_step"):
        assert np.array_equal(getattr(got, field), getattr(real, field)[::-1][:4])
    assert got.behaviours == real.behaviours
    logged = (tmp_path / "log.jsonl").read_text().splitlines()
    assert len(logged) == 1
    work = int(robot_steps(SPEC, real.termination_step[::-1][:4]).sum())
    assert f"{work}]" in logged[0]


def test_a_chromosome_the_reference_never_evaluated_is_refused_with_the_fix(
    tmp_path: Path,
) -> None:
    chromosomes = np.zeros((1, genome_layout(SPEC.organiser).n_genes))
    recorder = Recorder(evaluate)
    recorder(SPEC, chromosomes, 17)
    recorder.save(tmp_path / "reference.npz")
    emulated = Emulated(Reference(tmp_path / "reference.npz"), 1e12, tmp_path / "log.jsonl")
    with pytest.raises(LookupError, match="delete the reference"):
        emulated(SPEC, chromosomes, 18)  # another generation seed


def test_a_copy_stopped_at_step_s_ran_s_robot_steps_and_a_survivor_all() -> None:
    steps = np.array([[5, -1], [-1, -1]])
    assert robot_steps(SPEC, steps).tolist() == [35, 60]
