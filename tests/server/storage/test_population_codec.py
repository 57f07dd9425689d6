"""The population and result codecs give back exactly what they were given, whatever it is,
and a GA's offspring cost a small fraction of their raw bytes."""

from __future__ import annotations

import numpy as np
import pytest

from core.ga import algorithm as ga
from core.ga.config import GAConfig
from server.storage import population_codec, result_codec
from server.storage.errors import InvalidArgument
from server.storage.result_codec import StoredResult


def _bits(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array, dtype="<f8").tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_any_population_round_trips_bit_for_bit_against_any_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows, genes = rng.integers(1, 40, 2)
    reference = rng.normal(size=(int(rng.integers(1, 40)), genes))
    population = rng.normal(size=(rows, genes))
    # Some genes copied from anywhere in the reference's column, some awkward values.
    take = rng.random(population.shape) < 0.6
    source = rng.integers(0, reference.shape[0], population.shape)
    population[take] = reference[source, np.arange(genes)][take]
    population.flat[: min(3, population.size)] = [-0.0, 5e-324, -np.finfo(float).max][
        : min(3, population.size)
    ]
    for ref in (reference, None):
        data = population_codec.encode(population, ref)
        assert _bits(population_codec.decode(data, ref)) == _bits(population)


def test_a_reference_of_another_width_or_a_large_one_still_round_trips() -> None:
    rng = np.random.default_rng(1)
    population = rng.normal(size=(5, 7))
    narrow = rng.normal(size=(5, 6))
    data = population_codec.encode(population, narrow)  # stored on its own
    assert _bits(population_codec.decode(data, None)) == _bits(population)
    large = np.vstack([rng.normal(size=(70_000, 7)), population])
    data = population_codec.encode(population, large)
    assert _bits(population_codec.decode(data, large)) == _bits(population)


def test_a_coded_population_read_without_its_reference_is_refused() -> None:
    rng = np.random.default_rng(2)
    reference = rng.normal(size=(4, 3))
    data = population_codec.encode(reference[::-1], reference)
    with pytest.raises(InvalidArgument, match="reference"):
        population_codec.decode(data, None)
    with pytest.raises(InvalidArgument, match="not a stored population"):
        population_codec.decode(b"XX" + data[2:], reference)


def test_a_ga_generation_costs_under_a_tenth_of_its_raw_bytes() -> None:
    config = GAConfig(population_size=100, generations=50)
    state = ga.initial_state(config, 285, 3)
    rng = np.random.default_rng(0)
    previous, sizes = None, []
    for _ in range(12):
        population = ga.ask(config, state)
        data = population_codec.encode(population, previous)
        assert _bits(population_codec.decode(data, previous)) == _bits(population)
        sizes.append(len(data))
        state = ga.tell(config, state, population, rng.random(100))
        previous = population
    raw = 100 * 285 * 8
    assert sizes[0] > raw  # the first generation is random: stored raw
    assert max(sizes[1:]) < raw / 10


def test_results_round_trip_with_every_optional_value_missing_or_present() -> None:
    results = [
        StoredResult(7, 1.5, np.array([0.5, 1.0]).tobytes(), '{"reason":["survived"]}', None),
        StoredResult(2, -0.0, None, None, '{"B1.1":1.0}'),
        StoredResult(9, 5e-324, b"", "[]", "{}"),
    ]
    back = result_codec.decode(result_codec.encode(results))
    assert back == results
    assert np.signbit(back[1].fitness)
