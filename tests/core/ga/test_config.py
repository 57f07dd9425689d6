"""GAConfig: Table I defaults, bounds with helpful messages, immutability."""

import math

import pytest
from pydantic import ValidationError

from core.ga import GAConfig


def test_defaults_follow_table_one_and_wahde():
    config = GAConfig()
    assert (config.population_size, config.generations, config.elitism) == (100, 500, 1)
    assert (config.tournament_size, config.tournament_probability) == (2, 0.75)
    assert config.mutation_rate is None
    assert config.fitness_threshold is None


def test_default_mutation_rate_is_one_over_n_genes():
    assert GAConfig().resolved_mutation_rate(40) == pytest.approx(1 / 40)
    assert GAConfig(mutation_rate=0.3).resolved_mutation_rate(40) == 0.3
    with pytest.raises(ValueError, match="n_genes=0"):
        GAConfig().resolved_mutation_rate(0)


@pytest.mark.parametrize(
    ("field", "value", "bound_words"),
    [
        ("population_size", 1, "below the minimum 2"),
        ("population_size", 10_001, "exceeds the limit 10000"),
        ("generations", 0, "below the minimum 1"),
        ("generations", 1_000_000_000, "exceeds the limit 20000"),
        ("tournament_size", 1, "below the minimum 2"),
        ("tournament_probability", 0.5, "greater than 0.5"),
        ("tournament_probability", 1.01, "exceeds the limit 1.0"),
        ("crossover_probability", -0.1, "below the minimum 0.0"),
        ("mutation_rate", 0.0, "greater than 0.0"),
        ("mutation_rate", 1.5, "exceeds the limit 1.0"),
        ("creep_probability", 2.0, "exceeds the limit 1.0"),
        ("creep_size", 0.0, "greater than 0.0"),
        ("init_range", -1.0, "greater than 0.0"),
        ("elitism", -1, "below the minimum 0"),
    ],
)
def test_out_of_bound_value_is_rejected_with_field_value_bound_and_fix(field, value, bound_words):
    with pytest.raises(ValidationError) as info:
        GAConfig(**{field: value})
    message = str(info.value)
    assert f"ga.{field}={value!r}" in message
    assert bound_words in message
    assert any(fix in message for fix in ("raise it", "lower it"))


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_fitness_threshold_is_rejected(value):
    with pytest.raises(ValidationError, match=r"fitness_threshold.*not a finite number"):
        GAConfig(fitness_threshold=value)


def test_finite_fitness_threshold_is_accepted():
    assert GAConfig(fitness_threshold=-3.5).fitness_threshold == -3.5


def test_elitism_must_leave_room_for_offspring():
    assert GAConfig(population_size=10, elitism=9).elitism == 9
    with pytest.raises(ValidationError, match=r"ga\.elitism=10 must be below.*at most 9"):
        GAConfig(population_size=10, elitism=10)


def test_tournament_cannot_exceed_population():
    assert GAConfig(population_size=5, tournament_size=5).tournament_size == 5
    with pytest.raises(ValidationError, match=r"tournament_size=6 exceeds.*at most 5"):
        GAConfig(population_size=5, tournament_size=6)


def test_unknown_field_is_rejected():
    with pytest.raises(ValidationError, match="extra"):
        GAConfig(populaton_size=10)


def test_config_is_frozen():
    config = GAConfig()
    with pytest.raises(ValidationError):
        config.population_size = 3  # type: ignore[misc]


def test_config_round_trips_through_json():
    config = GAConfig(population_size=20, mutation_rate=0.05, fitness_threshold=1.0)
    assert GAConfig.model_validate_json(config.model_dump_json()) == config
