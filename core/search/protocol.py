"""The ask/tell protocol every search implements, and the search a spec asks for.

A coordinator (the in-process loop, the service's) only ever calls these: `initial_state`,
`ask`, `tell`, `stored` (what storage keeps after a generation) and `restored` (the state
back from it). Every state has `generation`, `stopped`, `stop_reason` and the best
chromosome seen (`best_chromosome`, `best_fitness`, `best_generation`), and `to_dict()`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from core.evaluation.organiser import genome_layout
from core.ga import STATE_FORMAT, GAState
from core.ga import initial_state as ga_initial_state
from core.ga import tell as ga_tell
from core.search import cma_es
from core.search.cma_state import CMA_STATE_FORMAT, CMAState
from core.search.ga import ask_spec
from core.spec import ExperimentSpec

SearchState = GAState | CMAState

#: The population and fitness of a stored generation, by number (for a state stored without
#: them).
GenerationReader = Callable[[int], tuple[np.ndarray, np.ndarray]]


class Search(Protocol):
    """What a search offers a coordinator."""

    name: str

    def initial_state(self, spec: ExperimentSpec) -> Any: ...

    def ask(self, spec: ExperimentSpec, state: Any) -> np.ndarray: ...

    def tell(
        self, spec: ExperimentSpec, state: Any, population: np.ndarray, fitness: np.ndarray
    ) -> Any: ...

    def stored(self, state: Any) -> dict[str, Any]: ...

    def restored(self, data: Mapping[str, Any], read: GenerationReader) -> Any: ...

    def carried(self, spec: ExperimentSpec) -> int: ...


class GASearch:
    """The paper's GA (`core.ga`)."""

    name = "ga"

    def initial_state(self, spec: ExperimentSpec) -> GAState:
        return ga_initial_state(spec.ga, genome_layout(spec.organiser).n_genes, spec.seed)

    def ask(self, spec: ExperimentSpec, state: GAState) -> np.ndarray:
        return ask_spec(spec, state)

    def tell(
        self, spec: ExperimentSpec, state: GAState, population: np.ndarray, fitness: np.ndarray
    ) -> GAState:
        return ga_tell(spec.ga, state, population, fitness)

    def stored(self, state: GAState) -> dict[str, Any]:
        """The state without its parents: they are the last generation's stored individuals."""
        return dataclasses.replace(state, parents=None, parent_fitness=None).to_dict()

    def restored(self, data: Mapping[str, Any], read: GenerationReader) -> GAState:
        state = GAState.from_dict(data)
        if state.parents is None and state.generation > 0:
            parents, fitness = read(state.generation - 1)
            state = dataclasses.replace(state, parents=parents, parent_fitness=fitness)
        return state

    def carried(self, spec: ExperimentSpec) -> int:
        """How many of a generation's best individuals go on unchanged (its elites)."""
        return max(1, spec.ga.elitism)


class CMASearch:
    """CMA-ES (`core.search.cma_es`)."""

    name = "cma-es"

    def initial_state(self, spec: ExperimentSpec) -> CMAState:
        return cma_es.initial_state(spec)

    def ask(self, spec: ExperimentSpec, state: CMAState) -> np.ndarray:
        return cma_es.ask(spec, state)

    def tell(
        self, spec: ExperimentSpec, state: CMAState, population: np.ndarray, fitness: np.ndarray
    ) -> CMAState:
        return cma_es.tell(spec, state, population, fitness)

    def stored(self, state: CMAState) -> dict[str, Any]:
        return state.to_dict()

    def restored(self, data: Mapping[str, Any], read: GenerationReader) -> CMAState:
        return CMAState.from_dict(data)

    def carried(self, spec: ExperimentSpec) -> int:
        """No individual goes on unchanged; its best is the one checked."""
        return 1


SEARCHES: dict[str, Search] = {"ga": GASearch(), "cma-es": CMASearch()}


def search_for(spec: ExperimentSpec) -> Search:
    """The search `spec.search.algorithm` names."""
    return SEARCHES[spec.search.algorithm]


def state_from_dict(data: Mapping[str, Any]) -> SearchState:
    """A stored state of either search, by its format (ValueError if it is neither)."""
    if data.get("format") == CMA_STATE_FORMAT:
        return CMAState.from_dict(data)
    if data.get("format") == STATE_FORMAT:
        return GAState.from_dict(data)
    raise ValueError(
        f"search state format {data.get('format')!r} is neither {STATE_FORMAT!r} nor "
        f"{CMA_STATE_FORMAT!r}; it was written by an incompatible version of umevo"
    )
