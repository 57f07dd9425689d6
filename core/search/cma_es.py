"""CMA-ES (the `cma` package) as an ask/tell search with explicit state, like the GA.

`ask(spec, state)` and `tell(spec, state, population, fitness)` are pure functions: each
rebuilds a `cma.CMAEvolutionStrategy` from the spec and the state's `STRATEGY_FIELDS`, draws
the generation's normal deviates from its own `SeedSequence` stream, and `tell` asks again
(the same population, checked bit for bit) before telling, so it needs nothing from the
process that asked. Fitness is maximised (cma minimises -fitness). See docs/MODEL.md,
"Second search: CMA-ES".
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable
from typing import Any

import cma
import cma.utilities.utils as cma_utils
import numpy as np

from core.evaluation.organiser import genome_layout
from core.ga.algorithm import StopReason
from core.ga.operators import FloatArray
from core.rng import STREAM_CMA
from core.search.cma_state import STRATEGY_FIELDS, CMAState, Value
from core.search.config import FULL_COVARIANCE_AUTO_MAX_GENES
from core.search.ranges import gene_ranges
from core.spec import ExperimentSpec

#: Sub-streams of STREAM_CMA: the initial mean, and each generation's normal deviates.
_X0, _SAMPLES = 0, 1


def covariance(spec: ExperimentSpec) -> str:
    """'full' or 'separable': what `search.cma.covariance` resolves to for the spec's layout."""
    chosen = spec.search.cma.covariance
    if chosen != "auto":
        return chosen
    n_genes = genome_layout(spec.organiser).n_genes
    return "full" if n_genes <= FULL_COVARIANCE_AUTO_MAX_GENES else "separable"


def box(spec: ExperimentSpec) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(lower, upper, scale) per gene: the initial interval's centre +- bound half-widths,
    and the half-width itself (the scale sigma0 is in)."""
    ranges = gene_ranges(spec)
    centre = (ranges.low + ranges.high) / 2.0
    scale = (ranges.high - ranges.low) / 2.0
    bound = spec.search.cma.bound
    return centre - bound * scale, centre + bound * scale, scale


def initial_state(spec: ExperimentSpec) -> CMAState:
    """The state before generation 0: the initial mean uniform in each gene's initial
    interval, drawn from the spec's seed (stream STREAM_CMA, 0)."""
    ranges = gene_ranges(spec)
    sequence = np.random.SeedSequence(entropy=spec.seed, spawn_key=(STREAM_CMA, _X0))
    u = np.random.default_rng(sequence).random(ranges.low.size)
    x0 = ranges.low + (ranges.high - ranges.low) * u
    return CMAState(
        seed=spec.seed,
        generation=0,
        n_genes=ranges.low.size,
        x0=x0,
        cma_version=cma.__version__,
    )


def samples_rng(seed: int, generation: int) -> np.random.Generator:
    """The generator of generation `generation`'s normal deviates; depends on nothing else."""
    sequence = np.random.SeedSequence(entropy=seed, spawn_key=(STREAM_CMA, _SAMPLES, generation))
    return np.random.default_rng(sequence)


def _randn(rng: np.random.Generator) -> Callable[..., np.ndarray]:
    def randn(*shape: int) -> np.ndarray:  # np.random.randn's signature, from our generator
        return rng.standard_normal(shape)

    return randn


def _options(spec: ExperimentSpec, randn: Callable[..., np.ndarray]) -> dict[str, Any]:
    lower, upper, scale = box(spec)
    return {
        "popsize": spec.ga.population_size,
        "CMA_diagonal": covariance(spec) == "separable",
        "CMA_stds": scale,
        "bounds": [lower, upper],
        "randn": randn,
        "seed": math.nan,  # never seed (or touch) numpy's global generator
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "maxiter": math.inf,
        "maxfevals": math.inf,
    }


def _located(strategy: Any, path: str) -> Any:
    return strategy if not path else getattr(strategy, path)


def strategy_of(spec: ExperimentSpec, state: CMAState) -> Any:
    """The `cma.CMAEvolutionStrategy` that `state` describes, sampling generation
    `state.generation` from its own stream."""
    if state.cma_version != cma.__version__:
        raise ValueError(
            f"the CMA-ES state was written with cma {state.cma_version}, this is cma "
            f"{cma.__version__}: install cma=={state.cma_version} to resume the run bit for bit"
        )
    if state.n_genes != genome_layout(spec.organiser).n_genes:
        raise ValueError(
            f"the CMA-ES state has {state.n_genes} genes but the spec's organiser needs "
            f"{genome_layout(spec.organiser).n_genes}; resume with the spec it started with"
        )
    randn = _randn(samples_rng(state.seed, state.generation))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cma warns about its own option choices
        strategy = cma.CMAEvolutionStrategy(
            np.array(state.x0), spec.search.cma.sigma0, _options(spec, randn)
        )
    for path, name in STRATEGY_FIELDS:
        key = f"{path}.{name}" if path else name
        if key not in state.strategy:
            continue
        value = state.strategy[key]
        if (path, name) == ("sp", "weights"):  # a list of its own class: fill it in
            weights = strategy.sp.weights
            weights[:] = [float(w) for w in np.asarray(value)]
            weights.finalized = True
            continue
        if isinstance(value, np.ndarray):
            value = value.copy(order="K")  # the strategy updates its arrays in place
        setattr(_located(strategy, path), name, value)
    if state.strategy:
        strategy._updateBDfromSM()  # its B, C, D views of the sampler, as after a tell
        strategy.timer = cma_utils.ElapsedWCTime()  # made by the first ask; times nothing here
    return strategy


def _snapshot(strategy: Any) -> dict[str, Value]:
    out: dict[str, Value] = {}
    for path, name in STRATEGY_FIELDS:
        owner = _located(strategy, path)
        if not hasattr(owner, name):
            continue  # e.g. the sampler of sep-CMA holds no C, B, D
        value = getattr(owner, name)
        if isinstance(value, list):
            value = np.array(value, dtype=np.float64)
        if isinstance(value, np.ndarray):
            value = np.array(value, dtype=np.float64, copy=True, order="K")
            value.flags.writeable = False
        out[f"{path}.{name}" if path else name] = value
    return out


def _asked(strategy: Any) -> FloatArray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.array(strategy.ask(), dtype=np.float64)


def ask(spec: ExperimentSpec, state: CMAState) -> FloatArray:
    """The population (ga.population_size, n_genes) of `state.generation`."""
    if state.stopped:
        raise ValueError(
            f"CMA-ES stopped ({state.stop_reason}) after generation {state.generation - 1}; "
            "start a new run to evolve further"
        )
    return _asked(strategy_of(spec, state))


def tell(spec: ExperimentSpec, state: CMAState, population: Any, fitness: Any) -> CMAState:
    """The state after `population` (as asked for `state.generation`) scored `fitness`.

    Raises ValueError for a stopped state, wrong shapes, non-finite values or a population
    that is not the one asked. Stops like the GA: "threshold" once the best fitness reaches
    ga.fitness_threshold, else "generations" after ga.generations generations."""
    if state.stopped:
        raise ValueError(f"cannot tell a stopped CMA-ES (stopped: {state.stop_reason})")
    shape = (spec.ga.population_size, state.n_genes)
    pop = np.asarray(population, dtype=np.float64)
    fit = np.asarray(fitness, dtype=np.float64)
    if pop.shape != shape:
        raise ValueError(f"population has shape {pop.shape}, expected {shape} (as asked)")
    if fit.shape != (shape[0],):
        raise ValueError(f"fitness has shape {fit.shape}, expected ({shape[0]},): one per row")
    if not np.all(np.isfinite(fit)):
        raise ValueError("fitness contains NaN or infinite values; give finite fitness values")
    strategy = strategy_of(spec, state)
    asked = _asked(strategy)
    if asked.tobytes() != np.ascontiguousarray(pop).tobytes():
        raise ValueError(
            f"the population told is not the one CMA-ES asks for generation {state.generation}; "
            "tell each generation's population exactly as asked"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        strategy.tell(list(asked), (-fit).tolist())
    best_row = int(np.argmax(fit))
    best = (state.best_chromosome, state.best_fitness, state.best_generation)
    if state.best_fitness is None or fit[best_row] > state.best_fitness:
        best = (pop[best_row], float(fit[best_row]), state.generation)
    generation = state.generation + 1
    threshold = spec.ga.fitness_threshold
    stop_reason: StopReason | None = None
    if threshold is not None and best[1] is not None and best[1] >= threshold:
        stop_reason = StopReason.THRESHOLD
    elif generation >= spec.ga.generations:
        stop_reason = StopReason.GENERATIONS
    return dataclasses.replace(
        state,
        generation=generation,
        strategy=_snapshot(strategy),
        best_chromosome=best[0],
        best_fitness=best[1],
        best_generation=best[2],
        stopped=stop_reason is not None,
        stop_reason=stop_reason,
    )
