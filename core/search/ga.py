"""The paper's GA asked with a spec's gene ranges."""

from __future__ import annotations

import numpy as np

from core.ga import GAState, ask
from core.search.ranges import gene_ranges
from core.spec import ExperimentSpec


def ask_spec(spec: ExperimentSpec, state: GAState) -> np.ndarray:
    """The GA's population of `state.generation` for `spec`, with the spec's gene ranges.

    Every caller that evolves a spec with the GA asks through here (or through
    `core.search.protocol.GASearch`), so the search options of the spec apply everywhere."""
    return ask(spec.ga, state, gene_ranges(spec))
