"""CMA-ES as a search: deterministic, its state explicit and bit-exact, equal to the `cma`
package's own unbroken strategy, bounded, and better than its start on the real simulator."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydantic import ValidationError

from core.evaluation.evaluate import evaluate
from core.evolution import evolve
from core.rng import (
    STREAM_BASELINE,
    STREAM_CMA,
    STREAM_ENVIRONMENT,
    STREAM_GENERATION,
    STREAM_ROBOT,
    STREAM_VALIDATION,
)
from core.search import cma_es
from core.search.cma_state import CMA_STATE_FORMAT, CMAState
from core.search.protocol import CMASearch, GASearch, search_for, state_from_dict
from core.spec import ExperimentSpec


def cma_spec(covariance: str = "auto", degree: int = 2, **ga: object) -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {
            "seed": 5,
            "organiser": {"degree": degree},
            "ga": {"population_size": 12, "generations": 200, **ga},
            "search": {"algorithm": "cma-es", "cma": {"covariance": covariance, "bound": 3}},
        }
    )


def sphere(population: np.ndarray) -> np.ndarray:
    weights = np.arange(1, population.shape[1] + 1)
    return -np.sum(weights * (population - 0.3) ** 2, axis=1)


def round_trip(state: CMAState) -> CMAState:
    return CMAState.from_dict(json.loads(json.dumps(state.to_dict())))


@pytest.mark.parametrize(("covariance", "degree"), [("separable", 2), ("full", 1), ("full", 2)])
def test_a_run_through_stored_states_is_the_unbroken_cma_strategy_bit_for_bit(
    covariance: str, degree: int
) -> None:
    """Every generation goes through JSON and a rebuilt strategy; one `CMAEvolutionStrategy`
    object run without a break asks exactly the same populations."""
    spec = cma_spec(covariance, degree)
    state = cma_es.initial_state(spec)
    unbroken = cma_es.strategy_of(spec, state)
    generations = 12 if covariance == "full" and degree == 2 else 25
    for g in range(generations):
        population = cma_es.ask(spec, state)
        state = round_trip(cma_es.tell(spec, state, population, sphere(population)))
        randn = cma_es._randn(cma_es.samples_rng(spec.seed, g))
        unbroken.sm.randn = unbroken.opts["randn"] = randn
        theirs = np.array(unbroken.ask())
        unbroken.tell(list(theirs), (-sphere(theirs)).tolist())
        assert theirs.tobytes() == population.tobytes(), f"generation {g} differs"
    assert state.generation == generations == state.strategy["countiter"]


def test_the_state_round_trips_bit_for_bit_and_names_its_format() -> None:
    spec = cma_spec("full", 1)
    state = cma_es.initial_state(spec)
    assert round_trip(state) == state  # fresh: no strategy yet
    for _ in range(3):
        population = cma_es.ask(spec, state)
        state = cma_es.tell(spec, state, population, sphere(population))
    restored = round_trip(state)
    assert restored == state and restored.to_dict()["format"] == CMA_STATE_FORMAT
    assert restored.strategy["sm.B"].tobytes() == state.strategy["sm.B"].tobytes()
    assert np.isfortran(restored.strategy["sm.B"])  # eigenvectors keep their layout
    assert isinstance(state_from_dict(state.to_dict()), CMAState)
    assert cma_es.ask(spec, restored).tobytes() == cma_es.ask(spec, state).tobytes()


def test_a_malformed_or_foreign_state_is_refused_with_its_reason() -> None:
    spec = cma_spec("separable")
    data = cma_es.initial_state(spec).to_dict()
    with pytest.raises(ValueError, match="format"):
        CMAState.from_dict({**data, "format": "umevo.cma.state/0"})
    with pytest.raises(ValueError, match="keys differ"):
        CMAState.from_dict({**data, "extra": 1})
    with pytest.raises(ValueError, match="unknown fields"):
        CMAState.from_dict({**data, "generation": 1, "strategy": {"ary": None}})
    with pytest.raises(ValueError, match="install cma=="):
        cma_es.ask(spec, CMAState.from_dict({**data, "cma_version": "0.0.1"}))
    with pytest.raises(ValueError, match="neither"):
        state_from_dict({"format": "other"})


def test_asking_is_a_pure_function_of_the_spec_and_never_touches_numpys_global_generator() -> None:
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    spec = cma_spec("separable")
    first = cma_es.ask(spec, cma_es.initial_state(spec))
    again = cma_es.ask(spec, cma_es.initial_state(spec))
    assert first.tobytes() == again.tobytes()
    assert np.array_equal(np.random.get_state()[1], before)
    reseeded = spec.model_copy(update={"seed": 6})
    other = cma_es.ask(reseeded, cma_es.initial_state(reseeded))
    assert other.tobytes() != first.tobytes()


def test_the_told_population_must_be_the_one_asked() -> None:
    spec = cma_spec("separable")
    state = cma_es.initial_state(spec)
    population = cma_es.ask(spec, state)
    forged = population.copy()
    forged[0, 0] += 1e-12
    with pytest.raises(ValueError, match="not the one CMA-ES asks"):
        cma_es.tell(spec, state, forged, sphere(forged))
    with pytest.raises(ValueError, match="finite"):
        cma_es.tell(spec, state, population, np.full(len(population), np.nan))


def test_every_gene_stays_within_its_bound_and_the_covariance_follows_the_layout() -> None:
    spec = cma_spec("auto")  # quartet, degree 2: 282 genes, above 100: separable
    assert cma_es.covariance(spec) == "separable"
    assert cma_es.covariance(cma_spec("auto", degree=1)) == "full"  # 48 genes
    lower, upper, _ = cma_es.box(spec)
    state = cma_es.initial_state(spec)
    for _ in range(5):
        population = cma_es.ask(spec, state)
        assert np.all(population >= lower) and np.all(population <= upper)
        state = cma_es.tell(spec, state, population, -np.sum(population, axis=1))  # pushes out
    assert "sm.C" not in state.strategy and state.strategy["sigma_vec.scaling"].shape == (282,)


def test_the_run_stops_like_the_ga_at_its_generations_or_threshold() -> None:
    spec = cma_spec("separable", generations=3)
    result = evolve(spec, evaluate_batch=lambda s, p, seed: _scored(p))
    assert result.state.stopped and result.state.generation == 3
    assert result.state.stop_reason == "generations"
    threshold = cma_spec("separable", generations=50, fitness_threshold=-1e9)
    stopped = evolve(threshold, evaluate_batch=lambda s, p, seed: _scored(p))
    assert stopped.state.stop_reason == "threshold" and stopped.state.generation == 1


class _Scored:
    def __init__(self, fitness: np.ndarray) -> None:
        self.fitness = fitness
        self.behaviour_share = np.zeros((len(fitness), 4))


def _scored(population: np.ndarray) -> _Scored:
    return _Scored(sphere(population))


def test_the_search_is_picked_by_the_spec_and_the_ga_stays_the_default() -> None:
    assert isinstance(search_for(ExperimentSpec()), GASearch)
    assert isinstance(search_for(cma_spec()), CMASearch)
    assert "search" not in ExperimentSpec().model_dump(mode="json")  # old dumps unchanged
    assert cma_spec().model_dump(mode="json")["search"]["algorithm"] == "cma-es"


@pytest.mark.parametrize(
    ("search", "extra", "field"),
    [
        ({"algorithm": "cmaes"}, {}, "search.algorithm"),
        ({"algorithm": "cma-es", "cma": {"sigma0": 0}}, {}, "search.cma.sigma0"),
        ({"algorithm": "cma-es", "cma": {"sigma0": 11}}, {}, "search.cma.sigma0"),
        ({"algorithm": "cma-es", "cma": {"bound": 0.5}}, {}, "search.cma.bound"),
        ({"algorithm": "cma-es", "cma": {"bound": 1e4}}, {}, "search.cma.bound"),
        ({"algorithm": "cma-es", "cma": {"covariance": "diag"}}, {}, "search.cma.covariance"),
        ({"algorithm": "cma-es", "cma": {"popsize": 3}}, {}, "search.cma.popsize"),
        (
            {"algorithm": "cma-es", "cma": {"covariance": "full"}},
            {"organiser": {"degree": 3}},
            "search.cma.covariance",
        ),
        (
            {"algorithm": "cma-es"},
            {"ga": {"initial_chromosomes": [[0.0] * 282]}},
            "ga.initial_chromosomes",
        ),
    ],
)
def test_a_bad_search_section_is_refused_naming_its_field(
    search: dict[str, object], extra: dict[str, object], field: str
) -> None:
    with pytest.raises(ValidationError) as caught:
        ExperimentSpec.model_validate({"search": search, **extra})
    errors = caught.value.errors()
    where = {".".join(str(p) for p in e["loc"]) for e in errors}
    assert field in where or any(field in e["msg"] for e in errors), errors


def test_the_cma_stream_is_its_own() -> None:
    others = {
        STREAM_ENVIRONMENT,
        STREAM_ROBOT,
        STREAM_GENERATION,
        STREAM_VALIDATION,
        STREAM_BASELINE,
        0x6A,  # the GA's
    }
    assert STREAM_CMA not in others


def test_a_small_cma_run_on_the_simulator_beats_its_first_generation() -> None:
    """Real evaluation (the second-edition model), the study's normalised variables, sep-CMA:
    the best of generations 10-14 beats the best of generation 0 on the same environments."""
    spec = ExperimentSpec.model_validate(
        {
            "seed": 2,
            "organiser": {"variable_scaling": "normalised"},
            "evaluation": {"copies": 2, "steps": 400},
            "ga": {"population_size": 16, "generations": 15},
            "search": {"algorithm": "cma-es"},
        }
    )
    result = evolve(spec)
    first = result.history[0].best_chromosome
    last = max(result.history[10:], key=lambda g: g.best).best_chromosome
    seeds = [101, 102, 103, 104]
    before = np.mean([evaluate(spec, first[None], s).fitness[0] for s in seeds])
    after = np.mean([evaluate(spec, last[None], s).fitness[0] for s in seeds])
    assert after > before, (before, after)


def test_the_cma_example_spec_is_the_quartet_at_table_is_sizes_searched_by_sep_cma() -> None:
    from pathlib import Path

    from server.specs import load_spec_file

    example = Path(__file__).resolve().parents[3] / "examples" / "cma-basic.yaml"
    spec = load_spec_file(example).spec
    assert spec.search.algorithm == "cma-es" and cma_es.covariance(spec) == "separable"
    assert (spec.ga.population_size, spec.ga.generations, spec.evaluation.copies) == (100, 500, 5)
