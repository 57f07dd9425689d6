"""Kernel versions: kernel 1 replays experiments stored before kernel 2 bit for bit; kernel 2
agrees with it to rounding and is itself deterministic, whatever the batch split."""

from __future__ import annotations

import importlib.util
import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.editions import merge_overrides
from core.evaluation.evaluate import evaluate, replay
from core.spec import ExperimentSpec
from tests.core.evaluation.kernel1_fixture import CASES, FIXTURE, GENERATION_SEED, chromosomes

_MIGRATION = Path(__file__).resolve().parents[3] / "migrations/versions/0009_kernel_1_specs.py"
_spec = importlib.util.spec_from_file_location("migration_0009", _MIGRATION)
assert _spec is not None and _spec.loader is not None
migration_0009 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(migration_0009)


@cache
def fixture() -> dict[str, Any]:
    return json.loads(FIXTURE.read_text())["cases"]


def _floats(values: list[Any]) -> np.ndarray:
    return np.vectorize(float.fromhex, otypes=[np.float64])(np.array(values, dtype=object))


def stored_spec(case: str) -> ExperimentSpec:
    """The fixture's stored spec (written before `evaluation.kernel` existed) as migration
    0009 leaves it."""
    text = json.dumps(fixture()[case]["spec"])
    migrated = migration_0009.kernel_1_spec(text)
    assert migrated is not None
    return ExperimentSpec.model_validate_json(migrated)


def test_the_fixture_predates_the_kernel_field_and_the_migration_marks_it_kernel_1() -> None:
    for case in CASES:
        assert "kernel" not in fixture()[case]["spec"]["evaluation"]
        assert stored_spec(case).evaluation.kernel == 1
    assert ExperimentSpec().evaluation.kernel == 2


@pytest.mark.parametrize("case", list(CASES))
def test_stored_chromosomes_replay_their_stored_results_bit_for_bit_on_kernel_1(
    case: str,
) -> None:
    stored = fixture()[case]
    result = evaluate(stored_spec(case), _floats(stored["chromosomes"]), stored["generation_seed"])
    assert [float(v).hex() for v in result.fitness] == stored["fitness"]
    assert [[float(v).hex() for v in row] for row in result.copy_fitness] == stored["copy_fitness"]
    assert result.termination.tolist() == stored["termination"]
    assert result.termination_step.tolist() == stored["termination_step"]


def test_a_kernel_1_replay_trace_ends_with_the_stored_copy_fitness() -> None:
    stored = fixture()["default_quartet"]
    genes = _floats(stored["chromosomes"])
    trace = replay(stored_spec("default_quartet"), genes[2], stored["generation_seed"])
    assert [float(v).hex() for v in trace.result.copy_fitness[0]] == stored["copy_fitness"][2]


def _pair(case: str, population: np.ndarray | None = None) -> tuple[Any, Any]:
    """Kernel 1's and kernel 2's results for a case's user spec."""
    one = ExperimentSpec.model_validate(merge_overrides(CASES[case], {"evaluation": {"kernel": 1}}))
    two = ExperimentSpec.model_validate(merge_overrides(CASES[case], {"evaluation": {"kernel": 2}}))
    genes = chromosomes(one) if population is None else population
    return evaluate(one, genes, GENERATION_SEED), evaluate(two, genes, GENERATION_SEED)


@cache
def _random_population() -> np.ndarray:
    """Many organisers of the default quartet: perturbed wander-and-avoid ones and random ones."""
    spec = ExperimentSpec.model_validate(CASES["default_quartet"])
    base = chromosomes(spec)
    rng = np.random.default_rng(99)
    careful = base[2] + rng.normal(0.0, 0.1, size=(40, base.shape[1]))
    wild = rng.uniform(-1.0, 1.0, size=(20, base.shape[1]))
    return np.concatenate([careful, wild])


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_2_ends_each_copy_as_kernel_1_does_with_fitness_within_rounding(case: str) -> None:
    one, two = _pair(case)
    assert np.array_equal(one.termination, two.termination)
    assert np.array_equal(one.termination_step, two.termination_step)
    np.testing.assert_allclose(two.copy_fitness, one.copy_fitness, rtol=1e-9, atol=1e-12)


def test_kernel_2_agrees_with_kernel_1_over_a_varied_population() -> None:
    one, two = _pair("default_quartet", _random_population())
    same_end = (one.termination == two.termination) & (one.termination_step == two.termination_step)
    assert same_end.mean() >= 0.95
    close = np.isclose(two.copy_fitness, one.copy_fitness, rtol=1e-6, atol=1e-9)
    assert close.mean() >= 0.95
    # Where they end alike, they earn alike to rounding.
    np.testing.assert_allclose(
        two.copy_fitness[same_end], one.copy_fitness[same_end], rtol=1e-6, atol=1e-9
    )


def test_kernel_2_gives_the_same_bits_in_any_batch_split_and_on_every_call() -> None:
    spec = ExperimentSpec.model_validate(CASES["default_quartet"])
    genes = _random_population()[:12]
    whole = evaluate(spec, genes, GENERATION_SEED)
    again = evaluate(spec, genes, GENERATION_SEED)
    parts = [evaluate(spec, genes[i : i + k], GENERATION_SEED) for i, k in ((0, 1), (1, 5), (6, 6))]
    reversed_order = evaluate(spec, genes[::-1], GENERATION_SEED)
    assert whole.copy_fitness.tobytes() == again.copy_fitness.tobytes()
    split = np.concatenate([p.copy_fitness for p in parts])
    assert whole.copy_fitness.tobytes() == split.tobytes()
    assert whole.copy_fitness.tobytes() == reversed_order.copy_fitness[::-1].tobytes()
    assert np.array_equal(
        whole.termination_step, np.concatenate([p.termination_step for p in parts])
    )


def test_a_kernel_2_replay_reproduces_its_evaluation_exactly() -> None:
    spec = ExperimentSpec.model_validate(CASES["drunkard_seeking"])
    genes = chromosomes(spec)
    result = evaluate(spec, genes, GENERATION_SEED)
    for b in (1, 2):
        trace = replay(spec, genes[b], GENERATION_SEED)
        assert trace.result.copy_fitness.tobytes() == result.copy_fitness[b : b + 1].tobytes()
