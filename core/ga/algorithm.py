"""Ask/tell generational GA with explicit, immutable, serialisable state.

A coordinator calls `ask(config, state)` for the population of `state.generation`, evaluates it,
and calls `tell(config, state, population, fitness)` for the next state, which it may store (via
`GAState.to_dict`) and resume in another process. The randomness of generation g is a pure
function of (seed, g), see `generation_rng`, so a resumed run asks bit-identical populations.
"""

from __future__ import annotations

import base64
import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.ga.config import MAX_GENES, GAConfig
from core.ga.operators import (
    FloatArray,
    GeneRanges,
    creep_mutation,
    gaussian_mutation,
    initial_population_in,
    single_point_crossover,
    tournament_select,
)

#: Spawn-key tag separating the GA's random stream from other users of the same run seed
#: (0x6A is arbitrary but fixed; changing it changes every evolved population).
GA_STREAM_TAG = 0x6A

#: Seeds are stored in databases as signed 64-bit integers.
MAX_SEED = 2**63 - 1

STATE_FORMAT = "umevo.ga.state/1"


class StopReason(enum.StrEnum):
    """Why a GA run stopped."""

    GENERATIONS = "generations"
    THRESHOLD = "threshold"


def generation_rng(seed: int, generation: int) -> np.random.Generator:
    """The generator for `generation` of the run seeded `seed`; depends on nothing else."""
    seq = np.random.SeedSequence(entropy=seed, spawn_key=(GA_STREAM_TAG, generation))
    return np.random.default_rng(seq)


def _frozen(array: Any, name: str, shape: tuple[int, ...]) -> FloatArray:
    """A read-only float64 copy of `array`, which must have `shape` and finite values."""
    out = np.array(array, dtype=np.float64, copy=True)
    if out.shape != shape:
        raise ValueError(f"GAState.{name} has shape {out.shape}, expected {shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"GAState.{name} contains NaN or infinite values")
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class GAState:
    """Everything the GA needs between generations; arrays are read-only copies.

    `generation` is the generation that `ask` will produce next. `parents`/`parent_fitness`
    are the population and fitness last told (None before generation 0 is told).
    `best_*` is the best chromosome seen in any generation (first one on ties)."""

    seed: int
    generation: int
    n_genes: int
    parents: FloatArray | None = None
    parent_fitness: FloatArray | None = None
    best_chromosome: FloatArray | None = None
    best_fitness: float | None = None
    best_generation: int | None = None
    stopped: bool = False
    stop_reason: StopReason | None = None

    def __post_init__(self) -> None:
        for name in ("seed", "generation", "n_genes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"GAState.{name}={value!r} must be an integer")
            object.__setattr__(self, name, int(value))
        if not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"GAState.seed={self.seed} must be in [0, 2**63 - 1]")
        if self.generation < 0:
            raise ValueError(f"GAState.generation={self.generation} must be >= 0")
        if not 1 <= self.n_genes <= MAX_GENES:
            raise ValueError(f"GAState.n_genes={self.n_genes} must be in [1, {MAX_GENES}]")
        if (self.parents is None) != (self.parent_fitness is None):
            raise ValueError("GAState.parents and parent_fitness must both be set or both None")
        if self.parents is not None:
            parents = np.asarray(self.parents)
            if parents.ndim != 2:
                raise ValueError(f"GAState.parents must be 2-D, got shape {parents.shape}")
            n = parents.shape[0]
            object.__setattr__(self, "parents", _frozen(parents, "parents", (n, self.n_genes)))
            object.__setattr__(
                self, "parent_fitness", _frozen(self.parent_fitness, "parent_fitness", (n,))
            )
        best = (self.best_chromosome, self.best_fitness, self.best_generation)
        if any(v is None for v in best) and not all(v is None for v in best):
            raise ValueError("GAState.best_chromosome, best_fitness, best_generation go together")
        if self.best_chromosome is not None and self.best_fitness is not None:
            chromosome = _frozen(self.best_chromosome, "best_chromosome", (self.n_genes,))
            object.__setattr__(self, "best_chromosome", chromosome)
            fitness = float(self.best_fitness)
            if not np.isfinite(fitness):
                raise ValueError(f"GAState.best_fitness={fitness} must be finite")
            object.__setattr__(self, "best_fitness", fitness)
        if self.stop_reason is not None:
            object.__setattr__(self, "stop_reason", StopReason(self.stop_reason))
        if bool(self.stopped) != (self.stop_reason is not None):
            raise ValueError("GAState.stopped must be True exactly when stop_reason is set")

    def __eq__(self, other: object) -> bool:
        """Bit-exact equality of every field (arrays compared byte for byte)."""
        return isinstance(other, GAState) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict; arrays are base64 of their little-endian float64 bytes."""
        return {
            "format": STATE_FORMAT,
            "seed": self.seed,
            "generation": self.generation,
            "n_genes": self.n_genes,
            "parents": _encode(self.parents),
            "parent_fitness": _encode(self.parent_fitness),
            "best_chromosome": _encode(self.best_chromosome),
            "best_fitness": self.best_fitness,
            "best_generation": self.best_generation,
            "stopped": self.stopped,
            "stop_reason": None if self.stop_reason is None else self.stop_reason.value,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> GAState:
        """Rebuild a state written by `to_dict`, bit for bit; ValueError if it is malformed."""
        if data.get("format") != STATE_FORMAT:
            raise ValueError(
                f"GA state format {data.get('format')!r} is not {STATE_FORMAT!r}; "
                "it was written by an incompatible version of umevo"
            )
        expected = set(cls.__dataclass_fields__) | {"format"}
        if set(data) != expected:
            raise ValueError(
                f"GA state keys differ from the expected ones: missing "
                f"{sorted(expected - set(data))}, unexpected {sorted(set(data) - expected)}"
            )
        best_fitness = data["best_fitness"]
        if best_fitness is not None and not isinstance(best_fitness, int | float):
            raise ValueError(f"GA state best_fitness={best_fitness!r} must be a number or null")
        if not isinstance(data["stopped"], bool):
            raise ValueError(f"GA state stopped={data['stopped']!r} must be a boolean")
        best_generation = data["best_generation"]
        if best_generation is not None and (
            isinstance(best_generation, bool) or not isinstance(best_generation, int)
        ):
            raise ValueError(f"GA state best_generation={best_generation!r} must be an integer")
        try:
            stop_reason = None if data["stop_reason"] is None else StopReason(data["stop_reason"])
        except ValueError:
            raise ValueError(
                f"GA state stop_reason={data['stop_reason']!r} is not one of "
                f"{[r.value for r in StopReason]} or null"
            ) from None
        return cls(
            seed=data["seed"],
            generation=data["generation"],
            n_genes=data["n_genes"],
            parents=_decode(data["parents"], "parents"),
            parent_fitness=_decode(data["parent_fitness"], "parent_fitness"),
            best_chromosome=_decode(data["best_chromosome"], "best_chromosome"),
            best_fitness=None if best_fitness is None else float(best_fitness),
            best_generation=best_generation,
            stopped=data["stopped"],
            stop_reason=stop_reason,
        )


def _encode(array: FloatArray | None) -> dict[str, Any] | None:
    if array is None:
        return None
    data = np.ascontiguousarray(array, dtype="<f8").tobytes()
    return {"dtype": "<f8", "shape": list(array.shape), "data": base64.b64encode(data).decode()}


def _decode(encoded: Any, name: str) -> FloatArray | None:
    if encoded is None:
        return None
    if not isinstance(encoded, Mapping) or set(encoded) != {"dtype", "shape", "data"}:
        raise ValueError(f"GA state {name} must be null or {{dtype, shape, data}}")
    if encoded["dtype"] != "<f8":
        raise ValueError(f"GA state {name} dtype {encoded['dtype']!r} is not '<f8'")
    shape = encoded["shape"]
    if not isinstance(shape, list) or not all(
        isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in shape
    ):
        raise ValueError(f"GA state {name} shape {shape!r} must be a list of sizes")
    try:
        raw = base64.b64decode(encoded["data"], validate=True)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"GA state {name} data is not valid base64: {exc}") from None
    if len(raw) != 8 * int(np.prod(shape, dtype=np.int64)):
        raise ValueError(f"GA state {name} holds {len(raw)} bytes, not 8 per entry of {shape}")
    return np.frombuffer(raw, dtype="<f8").astype(np.float64).reshape(shape)


def initial_state(config: GAConfig, n_genes: int, seed: int) -> GAState:
    """The state before generation 0 of a run with chromosomes of `n_genes` genes.

    The state does not embed `config`; pass the same config to every `ask`/`tell`."""
    config.resolved_mutation_rate(n_genes)  # fails early on n_genes < 1
    return GAState(seed=seed, generation=0, n_genes=n_genes)


def ask(config: GAConfig, state: GAState, ranges: GeneRanges | None = None) -> FloatArray:
    """The population (population_size, n_genes) of `state.generation`.

    Generation 0 is random, its first rows replaced by `config.initial_chromosomes`. Later
    generations start with `config.elitism` exact copies of the previous generation's best
    chromosomes (row 0 is its best, first on ties), followed by offspring bred by tournament
    selection, single-point crossover and mutation.

    `ranges` gives each gene's initial interval (see `core.evolution.gene_ranges`, which
    derives it from a spec); None means [-init_range, init_range] for every gene, which is
    refused when `config.abstract_init_range` asks for gene-specific ranges."""
    if state.stopped:
        raise ValueError(
            f"the GA stopped ({state.stop_reason}) after generation {state.generation - 1}; "
            "start a new run with initial_state() to evolve further"
        )
    ranges = _resolved_ranges(config, state.n_genes, ranges)
    rng = generation_rng(state.seed, state.generation)
    n = config.population_size
    if state.parents is None or state.parent_fitness is None:
        if state.generation != 0:
            raise ValueError(f"state at generation {state.generation} has no parents")
        return _seeded(config, initial_population_in(rng, n, ranges))

    if state.parents.shape[0] != n:
        raise ValueError(
            f"the state holds a population of {state.parents.shape[0]} but "
            f"ga.population_size={n}; resume a run with the configuration it was started with"
        )
    fitness = state.parent_fitness
    elite_idx = np.argsort(-fitness, kind="stable")[: config.elitism]
    n_offspring = n - config.elitism
    n_pairs = (n_offspring + 1) // 2
    chosen = tournament_select(
        rng, fitness, 2 * n_pairs, config.tournament_size, config.tournament_probability
    )
    mothers = state.parents[chosen[:n_pairs]]
    fathers = state.parents[chosen[n_pairs:]]
    child_a, child_b = single_point_crossover(rng, mothers, fathers, config.crossover_probability)
    offspring = np.concatenate([child_a, child_b])[:n_offspring]
    rate = config.resolved_mutation_rate(state.n_genes)
    if config.mutation == "gaussian":
        offspring = gaussian_mutation(
            rng, offspring, rate, config.creep_probability, config.mutation_sigma, ranges
        )
    else:
        offspring = creep_mutation(
            rng, offspring, rate, config.creep_probability, config.creep_size, ranges
        )
    return np.concatenate([state.parents[elite_idx], offspring])


def _resolved_ranges(config: GAConfig, n_genes: int, ranges: GeneRanges | None) -> GeneRanges:
    if ranges is None:
        if config.abstract_init_range is not None:
            raise ValueError(
                f"ga.abstract_init_range={config.abstract_init_range} needs each gene's kind; "
                "ask with core.evolution.gene_ranges(spec) (or core.evolution.ask_spec)"
            )
        return GeneRanges.uniform(n_genes, config.init_range)
    if ranges.n_genes != n_genes:
        raise ValueError(f"ranges cover {ranges.n_genes} genes but the state has {n_genes}")
    return ranges


def _seeded(config: GAConfig, population: FloatArray) -> FloatArray:
    """Generation 0 with its first rows replaced by the configured chromosomes."""
    seeds = config.initial_chromosomes
    if not seeds:
        return population
    rows = np.array(seeds, dtype=np.float64)
    if rows.shape[1] != population.shape[1]:
        raise ValueError(
            f"ga.initial_chromosomes have {rows.shape[1]} genes but the organiser needs "
            f"{population.shape[1]}; seed chromosomes of the spec's layout"
        )
    population[: rows.shape[0]] = rows
    return population


def tell(config: GAConfig, state: GAState, population: Any, fitness: Any) -> GAState:
    """The state after evaluating `population` (as asked for `state.generation`) to `fitness`.

    Raises ValueError for a stopped state, wrong shapes or non-finite values. Stops with
    "threshold" once the best fitness reaches `config.fitness_threshold`, else with
    "generations" once `config.generations` generations have been told."""
    if state.stopped:
        raise ValueError(
            f"cannot tell a stopped GA (stopped: {state.stop_reason}); ask/tell only until "
            "state.stopped is True"
        )
    shape = (config.population_size, state.n_genes)
    pop = np.asarray(population, dtype=np.float64)
    fit = np.asarray(fitness, dtype=np.float64)
    if pop.shape != shape:
        raise ValueError(f"population has shape {pop.shape}, expected {shape} (as asked)")
    if fit.shape != (shape[0],):
        raise ValueError(f"fitness has shape {fit.shape}, expected ({shape[0]},): one per row")
    if np.isnan(fit).any():
        raise ValueError(
            f"fitness contains NaN at rows {np.flatnonzero(np.isnan(fit))[:10].tolist()}; "
            "give failed evaluations a finite (e.g. very low) fitness"
        )
    if not np.all(np.isfinite(fit)):
        raise ValueError("fitness contains infinite values; use finite fitness values")
    if not np.all(np.isfinite(pop)):
        raise ValueError("population contains NaN or infinite genes; pass the asked population")

    best_row = int(np.argmax(fit))
    best_chromosome, best_fitness, best_generation = (
        state.best_chromosome,
        state.best_fitness,
        state.best_generation,
    )
    if best_fitness is None or fit[best_row] > best_fitness:
        best_chromosome = pop[best_row]
        best_fitness = float(fit[best_row])
        best_generation = state.generation

    generation = state.generation + 1
    stop_reason: StopReason | None = None
    if config.fitness_threshold is not None and best_fitness >= config.fitness_threshold:
        stop_reason = StopReason.THRESHOLD
    elif generation >= config.generations:
        stop_reason = StopReason.GENERATIONS
    return GAState(
        seed=state.seed,
        generation=generation,
        n_genes=state.n_genes,
        parents=pop,
        parent_fitness=fit,
        best_chromosome=best_chromosome,
        best_fitness=best_fitness,
        best_generation=best_generation,
        stopped=stop_reason is not None,
        stop_reason=stop_reason,
    )


def run(
    config: GAConfig,
    state: GAState,
    evaluate: Callable[[FloatArray], Any],
    ranges: GeneRanges | None = None,
) -> GAState:
    """Ask/tell from `state` (fresh or resumed) until the run stops.

    `evaluate` maps a (population_size, n_genes) population to one fitness per row."""
    while not state.stopped:
        population = ask(config, state, ranges)
        state = tell(config, state, population, evaluate(population))
    return state
