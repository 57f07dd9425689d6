"""Pure, vectorised GA operators in the style of Wahde (2008).

Every function takes an explicit `numpy.random.Generator` and never touches global randomness;
none modifies its array arguments. Populations are float64 arrays shaped (n, n_genes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class GeneRanges:
    """Per gene, the interval [low, high] that initialises it and that a redraw samples.

    A gene's *scale* is the half-width of its interval (init_range for [-init_range,
    init_range]); Gaussian mutation steps are proportional to it."""

    low: FloatArray
    high: FloatArray

    def __post_init__(self) -> None:
        low = np.array(self.low, dtype=np.float64, copy=True)
        high = np.array(self.high, dtype=np.float64, copy=True)
        if low.ndim != 1 or low.shape != high.shape or low.size < 1:
            raise ValueError(
                f"GeneRanges needs two equal 1-D arrays, got shapes {low.shape}, {high.shape}"
            )
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError("GeneRanges needs finite bounds with high > low for every gene")
        low.flags.writeable = False
        high.flags.writeable = False
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @classmethod
    def uniform(cls, n_genes: int, init_range: float) -> GeneRanges:
        """Every gene in [-init_range, init_range] (the first edition's only choice)."""
        if not init_range > 0:
            raise ValueError(f"init_range={init_range} must be positive")
        return cls(np.full(n_genes, -init_range), np.full(n_genes, init_range))

    @property
    def n_genes(self) -> int:
        return int(self.low.shape[0])

    @property
    def scale(self) -> FloatArray:
        """Half-width of each gene's interval."""
        result: FloatArray = (self.high - self.low) / 2
        return result


def initial_population(
    rng: np.random.Generator, n: int, n_genes: int, init_range: float
) -> FloatArray:
    """`n` chromosomes of `n_genes` genes, each uniform in [-init_range, init_range]."""
    if n < 1 or n_genes < 1:
        raise ValueError(f"initial_population needs n >= 1 and n_genes >= 1, got {n}, {n_genes}")
    if not init_range > 0:
        raise ValueError(f"init_range={init_range} must be positive")
    return rng.uniform(-init_range, init_range, size=(n, n_genes))


def initial_population_in(rng: np.random.Generator, n: int, ranges: GeneRanges) -> FloatArray:
    """`n` chromosomes, gene j uniform in [ranges.low[j], ranges.high[j]].

    With every interval [-r, r] this draws exactly what `initial_population(..., r)` draws."""
    if n < 1:
        raise ValueError(f"initial_population_in needs n >= 1, got {n}")
    return rng.uniform(ranges.low, ranges.high, size=(n, ranges.n_genes))


def tournament_contestants(
    rng: np.random.Generator, n_pop: int, n_select: int, size: int
) -> IndexArray:
    """(n_select, size) indices; each row holds `size` distinct individuals of `n_pop`."""
    if not 1 <= size <= n_pop:
        raise ValueError(f"tournament size={size} must be between 1 and the population {n_pop}")
    chosen = np.empty((n_select, size), dtype=np.intp)
    ordered = np.empty((n_select, 0), dtype=np.intp)
    for j in range(size):
        # Draw the r-th not-yet-chosen index: walking the chosen ones in ascending order and
        # stepping over each that is <= r maps r in [0, n_pop - j) onto the complement.
        r = rng.integers(0, n_pop - j, size=n_select).astype(np.intp)
        for c in range(j):
            r += r >= ordered[:, c]
        chosen[:, j] = r
        ordered = np.sort(chosen[:, : j + 1], axis=1)
    return chosen


def tournament_winners(
    rng: np.random.Generator, fitness: FloatArray, contestants: IndexArray, p_tour: float
) -> IndexArray:
    """One winner per row of `contestants`: the fittest wins with probability `p_tour`,
    otherwise the next fittest, and so on; the least fit is taken if all others lose."""
    if not 0.5 <= p_tour <= 1.0:
        raise ValueError(f"tournament probability p_tour={p_tour} must be in [0.5, 1]")
    n_select, size = contestants.shape
    # Stable sort on -fitness: fittest first, ties keep draw order.
    order = np.argsort(-fitness[contestants], axis=1, kind="stable")
    ranked = np.take_along_axis(contestants, order, axis=1)
    # Number of failed "fittest remaining wins" trials before a success is geometric.
    rank = np.minimum(rng.geometric(p_tour, size=n_select) - 1, size - 1)
    return ranked[np.arange(n_select), rank]


def tournament_select(
    rng: np.random.Generator, fitness: FloatArray, n_select: int, size: int, p_tour: float
) -> IndexArray:
    """Indices of `n_select` individuals chosen by tournament selection (maximisation)."""
    fitness = np.asarray(fitness, dtype=np.float64)
    if fitness.ndim != 1:
        raise ValueError(f"fitness must be 1-D, got shape {fitness.shape}")
    contestants = tournament_contestants(rng, fitness.shape[0], n_select, size)
    return tournament_winners(rng, fitness, contestants, p_tour)


def single_point_crossover(
    rng: np.random.Generator, a: FloatArray, b: FloatArray, p_c: float
) -> tuple[FloatArray, FloatArray]:
    """Cross each row pair (a[i], b[i]) with probability `p_c` at one cut point.

    The cut k is uniform in 1..n_genes-1, so both parents contribute; the children are
    a[:k] + b[k:] and b[:k] + a[k:]. Uncrossed pairs (and all pairs when n_genes == 1) are
    copied. Genes never change position."""
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(
            f"parents must be two equal (n_pairs, n_genes) arrays: {a.shape}, {b.shape}"
        )
    if not 0.0 <= p_c <= 1.0:
        raise ValueError(f"crossover probability p_c={p_c} must be in [0, 1]")
    n_pairs, n_genes = a.shape
    crossed = rng.random(n_pairs) < p_c
    drawn = np.asarray(rng.integers(1, max(n_genes, 2), size=n_pairs), dtype=np.int64)
    cut = np.where(crossed & (n_genes > 1), drawn, n_genes)
    from_a = np.arange(n_genes)[None, :] < cut[:, None]
    return np.where(from_a, a, b), np.where(from_a, b, a)


def creep_mutation(
    rng: np.random.Generator,
    genes: FloatArray,
    rate: float,
    p_creep: float,
    creep_size: float,
    init_range: float | GeneRanges,
) -> FloatArray:
    """Mutate each gene with probability `rate`: with probability `p_creep` add
    U(-creep_size/2, creep_size/2), otherwise redraw it uniformly in [-init_range, init_range]
    (or in its own interval when `init_range` is a `GeneRanges`).

    Creep is not clipped: genes are unbounded real coefficients and may drift beyond the
    initial range, which only bounds initialisation and redraws."""
    _check_mutation(rate, p_creep)
    if not creep_size > 0:
        raise ValueError(f"creep_size={creep_size} must be positive")
    shape = genes.shape
    mutate = rng.random(shape) < rate
    creep = rng.random(shape) < p_creep
    step = rng.uniform(-creep_size / 2, creep_size / 2, size=shape)
    redraw = _redraw(rng, shape, init_range)
    mutated = np.where(creep, genes + step, redraw)
    return np.where(mutate, mutated, genes)


def gaussian_mutation(
    rng: np.random.Generator,
    genes: FloatArray,
    rate: float,
    p_step: float,
    sigma: float,
    ranges: GeneRanges,
) -> FloatArray:
    """Mutate each gene with probability `rate`: with probability `p_step` add
    N(0, (sigma * scale_j)^2), where scale_j is gene j's half-width in `ranges`, otherwise
    redraw it uniformly in its interval. Steps are not clipped."""
    _check_mutation(rate, p_step)
    if not sigma > 0:
        raise ValueError(f"mutation sigma={sigma} must be positive")
    shape = genes.shape
    if shape[-1] != ranges.n_genes:
        raise ValueError(f"genes have {shape[-1]} columns but ranges cover {ranges.n_genes}")
    mutate = rng.random(shape) < rate
    step_not_redraw = rng.random(shape) < p_step
    step = rng.standard_normal(shape) * (sigma * ranges.scale)
    redraw = _redraw(rng, shape, ranges)
    mutated = np.where(step_not_redraw, genes + step, redraw)
    return np.where(mutate, mutated, genes)


def _check_mutation(rate: float, p_creep: float) -> None:
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"mutation rate={rate} must be in [0, 1]")
    if not 0.0 <= p_creep <= 1.0:
        raise ValueError(f"creep probability p_creep={p_creep} must be in [0, 1]")


def _redraw(
    rng: np.random.Generator, shape: tuple[int, ...], init_range: float | GeneRanges
) -> FloatArray:
    if isinstance(init_range, GeneRanges):
        return rng.uniform(init_range.low, init_range.high, size=shape)
    if not init_range > 0:
        raise ValueError(f"init_range={init_range} must be positive")
    return rng.uniform(-init_range, init_range, size=shape)
