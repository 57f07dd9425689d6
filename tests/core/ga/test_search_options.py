"""The GA's search options (docs/MODEL.md, "Search options"): Gaussian mutation, per-gene
initial ranges and seeded chromosomes. Defaults must draw exactly what the first edition drew."""

import numpy as np
import pytest
from pydantic import ValidationError

from core.ga import (
    GAConfig,
    GeneRanges,
    ask,
    creep_mutation,
    gaussian_mutation,
    initial_population,
    initial_population_in,
    initial_state,
    tell,
)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_uniform_ranges_draw_bit_for_bit_what_the_scalar_range_draws():
    ranges = GeneRanges.uniform(30, 2.5)
    assert initial_population_in(rng(1), 40, ranges).tobytes() == (
        initial_population(rng(1), 40, 30, 2.5).tobytes()
    )
    genes = initial_population(rng(2), 40, 30, 2.5)
    assert creep_mutation(rng(3), genes, 0.3, 0.5, 0.2, ranges).tobytes() == (
        creep_mutation(rng(3), genes, 0.3, 0.5, 0.2, 2.5).tobytes()
    )


def test_initial_population_in_draws_each_gene_in_its_own_interval():
    ranges = GeneRanges(np.array([-1.0, 2.0, -8.0]), np.array([1.0, 3.0, -4.0]))
    pop = initial_population_in(rng(4), 20_000, ranges)
    assert np.all(pop >= ranges.low) and np.all(pop <= ranges.high)
    np.testing.assert_allclose(pop.mean(axis=0), [0.0, 2.5, -6.0], atol=0.03)
    np.testing.assert_allclose(pop.std(axis=0), (ranges.high - ranges.low) / np.sqrt(12), rtol=0.02)


def test_gaussian_steps_have_sigma_times_the_gene_scale():
    ranges = GeneRanges(np.array([-1.0, -10.0, 0.0]), np.array([1.0, 10.0, 4.0]))
    np.testing.assert_array_equal(ranges.scale, [1.0, 10.0, 2.0])
    genes = np.zeros((40_000, 3))
    stepped = gaussian_mutation(rng(5), genes, 1.0, 1.0, 0.3, ranges)
    np.testing.assert_allclose(stepped.std(axis=0), [0.3, 3.0, 0.6], rtol=0.02)
    np.testing.assert_allclose(stepped.mean(axis=0), 0.0, atol=0.05)
    redrawn = gaussian_mutation(rng(6), genes, 1.0, 0.0, 0.3, ranges)
    assert np.all(redrawn >= ranges.low) and np.all(redrawn <= ranges.high)


def test_gaussian_mutation_changes_genes_at_the_mutation_rate_and_not_its_input():
    genes = initial_population(rng(7), 200, 500, 1.0)
    before = genes.copy()
    ranges = GeneRanges.uniform(500, 1.0)
    for rate in (0.01, 0.1, 0.5):
        mutated = gaussian_mutation(rng(8), genes, rate, 0.8, 0.5, ranges)
        assert (mutated != genes).mean() == pytest.approx(rate, abs=0.004 + 0.02 * rate)
    assert np.array_equal(genes, before)


def test_ask_uses_gaussian_mutation_when_configured():
    creep = GAConfig(population_size=40, mutation_rate=1.0, creep_probability=1.0, elitism=0)
    gaussian = creep.model_copy(update={"mutation": "gaussian", "mutation_sigma": 2.0})
    for config, spread in ((creep, 0.2 / np.sqrt(12)), (gaussian, 2.0)):
        # Identical all-zero parents: crossover changes nothing, so children are the steps.
        state = tell(config, initial_state(config, 500, seed=3), np.zeros((40, 500)), np.zeros(40))
        steps = ask(config, state)
        assert steps.std() == pytest.approx(spread, rel=0.02)


def test_abstract_init_range_without_gene_ranges_is_refused():
    config = GAConfig(abstract_init_range=3.0)
    with pytest.raises(ValueError, match="gene_ranges"):
        ask(config, initial_state(config, 10, seed=1))


def test_ranges_of_another_length_are_refused():
    config = GAConfig()
    with pytest.raises(ValueError, match="ranges cover 5 genes"):
        ask(config, initial_state(config, 10, seed=1), GeneRanges.uniform(5, 1.0))


def test_seeded_chromosomes_replace_the_first_rows_of_generation_zero_only():
    seeds = ((5.0, -4.0, 100.0, 0.0), (1.0, 2.0, 3.0, 4.0))
    plain = GAConfig(population_size=6)
    seeded = plain.model_copy(update={"initial_chromosomes": seeds})
    population = ask(seeded, initial_state(seeded, 4, seed=9))
    np.testing.assert_array_equal(population[:2], np.array(seeds))
    unseeded = ask(plain, initial_state(plain, 4, seed=9))
    assert population[2:].tobytes() == unseeded[2:].tobytes()


def test_a_seeded_best_survives_by_elitism():
    seeds = ((50.0, 50.0, 50.0, 50.0),)
    config = GAConfig(population_size=8, elitism=1, initial_chromosomes=seeds)
    state = initial_state(config, 4, seed=2)
    population = ask(config, state)
    fitness = -np.abs(population - 50.0).sum(axis=1)  # the seed is the optimum
    state = tell(config, state, population, fitness)
    np.testing.assert_array_equal(ask(config, state)[0], seeds[0])
    np.testing.assert_array_equal(state.best_chromosome, seeds[0])


def test_seeded_chromosomes_of_the_wrong_length_are_refused_when_asked():
    config = GAConfig(population_size=4, initial_chromosomes=((1.0, 2.0),))
    with pytest.raises(ValueError, match="have 2 genes but the organiser needs 3"):
        ask(config, initial_state(config, 3, seed=1))


@pytest.mark.parametrize(
    ("seeds", "match"),
    [
        ([[0.0]] * 5, "holds 5 chromosomes, more than ga.population_size=4"),
        ([[0.0, float("inf")]], r"initial_chromosomes\[0\]\[1\]=inf is not a finite number"),
        ([[0.0, float("nan")]], r"initial_chromosomes\[0\]\[1\]=nan is not a finite number"),
        ([[0.0, "a"]], r"initial_chromosomes\[0\]\[1\]='a' is not a finite number"),
        ([[1.0], [1.0, 2.0]], "different lengths"),
        ([[]], r"initial_chromosomes\[0\] must be a list of 1 to"),
    ],
)
def test_bad_seeded_chromosomes_are_refused_with_field_value_and_fix(seeds, match):
    with pytest.raises(ValidationError, match=match):
        GAConfig(population_size=4, initial_chromosomes=seeds)


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("mutation_sigma", 0.0, "greater than 0.0"),
        ("mutation_sigma", 1000.0, "exceeds the limit 100.0"),
        ("abstract_init_range", 0.0, "greater than 0.0"),
        ("abstract_init_range", 1e7, "exceeds the limit"),
    ],
)
def test_search_option_bounds_name_field_value_and_fix(field, value, words):
    with pytest.raises(ValidationError) as info:
        GAConfig(**{field: value})
    assert f"ga.{field}={value!r}" in str(info.value) and words in str(info.value)


def test_unknown_mutation_operator_is_refused():
    with pytest.raises(ValidationError, match=r"creep.*gaussian"):
        GAConfig(mutation="uniform")


def test_config_with_seeds_round_trips_through_json_and_hashes():
    config = GAConfig(population_size=4, initial_chromosomes=[[1.0, 2.5]], mutation="gaussian")
    again = GAConfig.model_validate_json(config.model_dump_json())
    assert again == config and hash(again) == hash(config)
