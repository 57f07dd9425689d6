"""The pure operators: initialisation, tournament selection, crossover, creep mutation."""

import numpy as np
import pytest

from core.ga import (
    creep_mutation,
    initial_population,
    single_point_crossover,
    tournament_contestants,
    tournament_select,
    tournament_winners,
)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_initial_population_is_uniform_within_range():
    pop = initial_population(rng(), 400, 50, 2.5)
    assert pop.shape == (400, 50) and pop.dtype == np.float64
    assert pop.min() >= -2.5 and pop.max() <= 2.5
    # Uniform on [-2.5, 2.5]: mean 0, variance 25/12.
    assert abs(pop.mean()) < 0.03
    assert pop.var() == pytest.approx(2.5**2 / 3, rel=0.03)


def test_tournament_contestants_are_distinct_within_each_tournament():
    contestants = tournament_contestants(rng(), 7, 5000, 4)
    assert contestants.shape == (5000, 4)
    assert contestants.min() >= 0 and contestants.max() < 7
    assert all(len(set(row)) == 4 for row in contestants.tolist())
    # Every index appears about equally often (4/7 of the tournaments).
    counts = np.bincount(contestants.ravel(), minlength=7) / 5000
    assert np.allclose(counts, 4 / 7, atol=0.03)


def test_tournament_pressure():
    fitness = np.arange(10, dtype=np.float64)
    # p_tour = 1 with size 2: every winner is the fitter of its pair.
    contestants = tournament_contestants(rng(1), 10, 5000, 2)
    winners = tournament_winners(rng(2), fitness, contestants, 1.0)
    assert np.array_equal(fitness[winners], fitness[contestants].max(axis=1))
    # p_tour = 0.5 is unbiased: every individual is selected about 1/10 of the time.
    unbiased = tournament_select(rng(3), fitness, 20_000, 2, 0.5)
    assert np.allclose(np.bincount(unbiased, minlength=10) / 20_000, 0.1, atol=0.01)
    # Higher p_tour gives a higher mean selected fitness. Expected for size 2 with fitness
    # 0..9: the pair max has mean 6.33 and the pair min 2.67, so the mean is
    # 2.67 + p * 3.67.
    means = [tournament_select(rng(4), fitness, 20_000, 2, p).mean() for p in (0.5, 0.75, 1.0)]
    assert means[0] < means[1] < means[2]
    for p, mean in zip((0.5, 0.75, 1.0), means, strict=True):
        assert mean == pytest.approx(8 / 3 + p * 11 / 3, abs=0.1)


def test_tournament_with_larger_size_follows_geometric_ranks():
    fitness = np.array([5.0, 1.0, 3.0])
    contestants = np.tile([1, 2, 0], (20_000, 1))  # all three, in scrambled order
    winners = tournament_winners(rng(5), fitness, contestants, 0.75)
    freq = np.bincount(winners, minlength=3) / 20_000
    # Fittest (0) wins with p, second (2) with p(1-p), least fit (1) with the rest.
    assert freq == pytest.approx([0.75, 0.0625, 0.1875], abs=0.01)


def test_tournament_rejects_bad_arguments():
    with pytest.raises(ValueError, match="p_tour"):
        tournament_select(rng(), np.zeros(5), 3, 2, 0.4)
    with pytest.raises(ValueError, match="tournament size"):
        tournament_select(rng(), np.zeros(5), 3, 6, 0.75)


def test_crossover_preserves_genes_positionally():
    n_pairs, n_genes = 2000, 8
    a = np.arange(n_pairs * n_genes, dtype=np.float64).reshape(n_pairs, n_genes)
    b = -a - 1.0  # every value in b differs from every value in a
    child_a, child_b = single_point_crossover(rng(6), a, b, 0.7)
    # Position j of each child comes from position j of a parent, and the pair swaps genes.
    assert np.all((child_a == a) | (child_a == b))
    assert np.array_equal(np.where(child_a == a, b, a), child_b)
    # Single point: child_a is a prefix of a followed by a suffix of b.
    from_a = child_a == a
    assert np.all(np.diff(from_a.astype(int), axis=1) <= 0)
    crossed = ~from_a.all(axis=1)
    assert np.all(from_a[crossed, 0]) and not np.any(from_a[crossed, -1])  # both contribute
    assert crossed.mean() == pytest.approx(0.7, abs=0.03)
    # Cut points 1..n_genes-1 are about equally likely.
    cuts = from_a[crossed].sum(axis=1)
    assert set(np.unique(cuts).tolist()) == set(range(1, n_genes))


def test_crossover_with_zero_probability_copies_parents():
    a, b = rng(7).random((50, 5)), rng(8).random((50, 5))
    child_a, child_b = single_point_crossover(rng(9), a, b, 0.0)
    assert np.array_equal(child_a, a) and np.array_equal(child_b, b)
    # A single gene cannot be cut.
    one_a, one_b = single_point_crossover(rng(9), a[:, :1], b[:, :1], 1.0)
    assert np.array_equal(one_a, a[:, :1]) and np.array_equal(one_b, b[:, :1])


def test_mutation_rate_matches_configuration():
    genes = initial_population(rng(10), 200, 500, 1.0)
    before = genes.copy()
    for rate in (0.01, 0.1, 0.5):
        mutated = creep_mutation(rng(11), genes, rate, 0.8, 0.2, 1.0)
        assert (mutated != genes).mean() == pytest.approx(rate, abs=0.004 + 0.02 * rate)
    assert np.array_equal(genes, before)  # the input is not modified


def test_creep_moves_by_at_most_half_the_creep_size_and_redraw_stays_in_range():
    genes = np.full((100, 100), 0.95)
    creep = creep_mutation(rng(12), genes, 1.0, 1.0, 0.2, 1.0)
    assert np.all(np.abs(creep - genes) <= 0.1) and creep.max() > 1.0  # creep is not clipped
    assert np.abs(creep - genes).mean() == pytest.approx(0.05, abs=0.005)
    redraw = creep_mutation(rng(13), genes, 1.0, 0.0, 0.2, 1.0)
    assert redraw.min() >= -1.0 and redraw.max() <= 1.0 and abs(redraw.mean()) < 0.03
    mixed = creep_mutation(rng(14), genes, 1.0, 0.8, 0.2, 1.0)
    assert (np.abs(mixed - genes) <= 0.1).mean() == pytest.approx(0.8 + 0.2 * 0.15 / 2, abs=0.015)
