"""ask/tell: elitism, determinism, stopping, input checks, and that it optimises."""

import numpy as np
import pytest

from core.ga import GAConfig, GAState, StopReason, ask, generation_rng, initial_state, run, tell


def sphere(population: np.ndarray) -> np.ndarray:
    """Maximum 0 at the origin."""
    return -np.sum(population**2, axis=1)


def advance(config: GAConfig, state: GAState, n: int) -> GAState:
    for _ in range(n):
        population = ask(config, state)
        state = tell(config, state, population, sphere(population))
    return state


def test_generation_zero_is_uniform_in_init_range():
    config = GAConfig(population_size=50, init_range=3.0)
    population = ask(config, initial_state(config, 6, seed=1))
    assert population.shape == (50, 6)
    assert population.min() >= -3.0 and population.max() <= 3.0


@pytest.mark.parametrize("elitism", [1, 3])
def test_elite_survives_unchanged(elitism):
    config = GAConfig(population_size=20, elitism=elitism, mutation_rate=1.0, generations=50)
    state = initial_state(config, 5, seed=7)
    rng = np.random.default_rng(0)
    for _ in range(6):
        population = ask(config, state)
        fitness = rng.normal(size=20)  # noisy fitness: the elite is not always best again
        following = ask(config, tell(config, state, population, fitness))
        top = np.argsort(-fitness, kind="stable")[:elitism]
        assert following[:elitism].tobytes() == population[top].tobytes()
        # Offspring all mutate (rate 1), so no other row is an exact copy of the best.
        assert not any(np.array_equal(row, population[top[0]]) for row in following[elitism:])
        state = tell(config, state, population, fitness)


def test_without_elitism_the_best_is_not_copied():
    config = GAConfig(population_size=20, elitism=0, mutation_rate=1.0)
    state = initial_state(config, 5, seed=7)
    population = ask(config, state)
    fitness = sphere(population)
    following = ask(config, tell(config, state, population, fitness))
    assert not any(np.array_equal(row, population[np.argmax(fitness)]) for row in following)


def test_ask_is_pure_function_of_seed_and_generation():
    config = GAConfig(population_size=30)
    state = advance(config, initial_state(config, 4, seed=11), 3)
    snapshot = state.to_dict()
    first = ask(config, state)
    assert np.array_equal(first, ask(config, state))
    assert state.to_dict() == snapshot  # ask neither changes the state nor depends on history
    # Global numpy randomness plays no part.
    np.random.seed(123)
    np.random.random(100)
    assert np.array_equal(first, ask(config, state))
    # A separately built run with the same seed asks the same generations.
    replay = advance(config, initial_state(config, 4, seed=11), 3)
    assert np.array_equal(first, ask(config, replay))
    # Another seed gives another population.
    other = advance(config, initial_state(config, 4, seed=12), 3)
    assert not np.array_equal(first, ask(config, other))


def test_generation_rng_depends_only_on_seed_and_generation():
    draw = generation_rng(5, 9).random(4)
    assert np.array_equal(draw, generation_rng(5, 9).random(4))
    assert not np.array_equal(draw, generation_rng(5, 10).random(4))
    assert not np.array_equal(draw, generation_rng(6, 9).random(4))


def test_tell_tracks_best_so_far():
    config = GAConfig(population_size=4, generations=10)
    state = initial_state(config, 2, seed=0)
    pop0 = ask(config, state)
    state = tell(config, state, pop0, np.array([1.0, 5.0, 2.0, 5.0]))
    assert (state.best_fitness, state.best_generation, state.generation) == (5.0, 0, 1)
    assert np.array_equal(state.best_chromosome, pop0[1])  # first on ties
    pop1 = ask(config, state)
    state = tell(config, state, pop1, np.array([4.0, 0.0, 0.0, 0.0]))  # worse: best kept
    assert (state.best_fitness, state.best_generation) == (5.0, 0)
    assert np.array_equal(state.parent_fitness, [4.0, 0.0, 0.0, 0.0])
    pop2 = ask(config, state)
    state = tell(config, state, pop2, np.array([0.0, 0.0, 9.0, 0.0]))
    assert (state.best_fitness, state.best_generation) == (9.0, 2)
    assert np.array_equal(state.best_chromosome, pop2[2])


def test_stops_after_generations():
    config = GAConfig(population_size=10, generations=3)
    state = initial_state(config, 3, seed=2)
    tells = 0
    while not state.stopped:
        state = advance(config, state, 1)
        tells += 1
    assert tells == 3 and state.generation == 3
    assert state.stop_reason is StopReason.GENERATIONS
    with pytest.raises(ValueError, match="stopped"):
        ask(config, state)
    with pytest.raises(ValueError, match="cannot tell a stopped GA"):
        tell(config, state, np.zeros((10, 3)), np.zeros(10))


def test_stops_at_fitness_threshold():
    config = GAConfig(population_size=10, generations=100, fitness_threshold=3.0)
    state = initial_state(config, 3, seed=2)
    for generation, best in enumerate([1.0, 2.9, 3.0]):
        population = ask(config, state)
        assert not state.stopped
        fitness = np.zeros(10)
        fitness[4] = best
        state = tell(config, state, population, fitness)
        assert state.generation == generation + 1
    assert state.stopped and state.stop_reason is StopReason.THRESHOLD
    assert state.best_fitness == 3.0 and state.generation == 3


def test_threshold_wins_over_generations_when_both_are_reached():
    config = GAConfig(population_size=4, generations=1, fitness_threshold=0.0)
    state = initial_state(config, 2, seed=0)
    state = tell(config, state, ask(config, state), np.zeros(4))
    assert state.stop_reason is StopReason.THRESHOLD


@pytest.mark.parametrize(
    ("population", "fitness", "match"),
    [
        (np.zeros((9, 3)), np.zeros(9), "population has shape"),
        (np.zeros((10, 4)), np.zeros(10), "population has shape"),
        (np.zeros((10, 3)), np.zeros(11), "fitness has shape"),
        (np.zeros((10, 3)), np.zeros((10, 1)), "fitness has shape"),
        (np.zeros((10, 3)), np.array([0.0] * 9 + [np.nan]), "NaN at rows \\[9\\]"),
        (np.zeros((10, 3)), np.array([0.0] * 9 + [np.inf]), "infinite"),
        (np.full((10, 3), np.nan), np.zeros(10), "population contains NaN"),
    ],
)
def test_tell_rejects_bad_inputs(population, fitness, match):
    config = GAConfig(population_size=10)
    with pytest.raises(ValueError, match=match):
        tell(config, initial_state(config, 3, seed=0), population, fitness)


def test_ask_rejects_config_with_other_population_size():
    config = GAConfig(population_size=10)
    state = advance(config, initial_state(config, 3, seed=0), 1)
    with pytest.raises(ValueError, match=r"population of 10 but ga\.population_size=12"):
        ask(GAConfig(population_size=12), state)


def test_population_size_holds_for_odd_offspring_counts():
    config = GAConfig(population_size=11, elitism=2)  # 9 offspring from 5 pairs
    state = advance(config, initial_state(config, 4, seed=3), 1)
    assert ask(config, state).shape == (11, 4)


def test_ga_improves_on_simple_function():
    config = GAConfig(generations=30)
    state = initial_state(config, 10, seed=2024)
    population = ask(config, state)
    state = tell(config, state, population, sphere(population))
    initial_best = state.best_fitness
    state = run(config, state, sphere)
    assert state.stop_reason is StopReason.GENERATIONS and state.generation == 30
    # A random best of 100 points in [-1, 1]^10 is about -1; 30 generations get within 0.2.
    assert initial_best < -0.5
    assert state.best_fitness > -0.2
    assert state.best_fitness > initial_best / 5
    # Best-so-far equals the elite of the last generation (deterministic fitness).
    assert state.best_fitness == state.parent_fitness.max()
