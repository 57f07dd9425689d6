"""evaluate() and replay(): determinism, independence of batching, exact replay."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from core.evaluation.evaluate import evaluate, replay, robot_keys
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec

SPEC = ExperimentSpec(evaluation={"copies": 3, "steps": 300, "battery_life_s": 4.0})


def _population(n: int, seed: int = 0) -> np.ndarray:
    layout = genome_layout(SPEC.organiser)
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, layout.n_genes))


def test_result_shapes_and_shares_sum_to_one():
    result = evaluate(SPEC, _population(4), generation_seed=11)
    assert result.fitness.shape == (4,)
    assert result.copy_fitness.shape == (4, 3)
    assert result.termination.shape == (4, 3)
    assert result.behaviour_share.shape == (4, 4)
    np.testing.assert_allclose(result.behaviour_share.sum(axis=1), 1.0)
    np.testing.assert_array_equal(result.fitness, result.copy_fitness.sum(axis=1))


def test_minimum_measure_combines_copies_by_min():
    spec = SPEC.model_copy(
        update={"evaluation": SPEC.evaluation.model_copy(update={"fitness_measure": "min"})}
    )
    result = evaluate(spec, _population(3), generation_seed=11)
    np.testing.assert_array_equal(result.fitness, result.copy_fitness.min(axis=1))


@pytest.mark.parametrize("batch", [1, 7, 100])
def test_result_of_a_chromosome_does_not_depend_on_its_batch(batch):
    population = _population(100)
    whole = evaluate(SPEC, population, generation_seed=5)
    for start in range(0, 100, batch)[:3]:
        part = evaluate(SPEC, population[start : start + batch], generation_seed=5)
        np.testing.assert_array_equal(part.copy_fitness, whole.copy_fitness[start : start + batch])
        np.testing.assert_array_equal(
            part.termination_step, whole.termination_step[start : start + batch]
        )


def test_result_does_not_depend_on_position_in_batch():
    population = _population(6)
    forward = evaluate(SPEC, population, generation_seed=5)
    backward = evaluate(SPEC, population[::-1].copy(), generation_seed=5)
    np.testing.assert_array_equal(forward.copy_fitness, backward.copy_fitness[::-1])


def test_generation_seed_changes_the_moving_obstacles_and_so_the_result():
    population = _population(20)
    a = evaluate(SPEC, population, generation_seed=1)
    b = evaluate(SPEC, population, generation_seed=2)
    assert not np.array_equal(a.copy_fitness, b.copy_fitness)


def test_replay_reproduces_evaluated_fitness_exactly():
    population = _population(5)
    result = evaluate(SPEC, population, generation_seed=9)
    for k in range(5):
        trace = replay(SPEC, population[k], generation_seed=9)
        np.testing.assert_array_equal(trace.result.copy_fitness[0], result.copy_fitness[k])
        assert trace.poses.shape == (3, 301, 3)
        steps = trace.result.termination_step[0]
        for c in range(3):
            end = 300 if steps[c] < 0 else steps[c]
            assert np.all(trace.active[c, :end] >= 0)
            assert np.all(trace.active[c, end:] == -1)


def test_replay_trace_shows_the_highest_utility_behaviour_active():
    trace = replay(SPEC, _population(1, seed=3)[0], generation_seed=9)
    alive = trace.active[0] >= 0
    winners = np.argmax(trace.utilities[0][alive], axis=1)
    np.testing.assert_array_equal(winners, trace.active[0][alive])


def test_robot_keys_depend_on_chromosome_bytes_not_index():
    population = _population(3)
    keys = robot_keys(population, 7, copies=2).reshape(3, 2)
    swapped = robot_keys(population[[2, 0, 1]], 7, copies=2).reshape(3, 2)
    np.testing.assert_array_equal(keys[[2, 0, 1]], swapped)
    assert len(np.unique(keys)) == 6


def test_rejects_wrong_genome_length_and_nan():
    with pytest.raises(ValueError, match="shape"):
        evaluate(SPEC, np.zeros((2, 5)), generation_seed=0)
    bad = _population(1)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        evaluate(SPEC, bad, generation_seed=0)


def test_same_fitness_in_another_process():
    population = _population(4)
    here = evaluate(SPEC, population, generation_seed=21).copy_fitness
    code = (
        "import numpy as np, sys;"
        "from tests.core.evaluation.test_evaluate import SPEC, _population;"
        "from core.evaluation.evaluate import evaluate;"
        "sys.stdout.write(evaluate(SPEC, _population(4), 21).copy_fitness.tobytes().hex())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert bytes.fromhex(out.stdout.strip()) == here.tobytes()
