"""The organiser's static description for the kernels: which behaviour sits in which slot."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from core.behaviours.registry import BEHAVIOURS
from core.um.genome import GenomeLayout

N_SENSORS = 8


@lru_cache(maxsize=64)
def genome_layout(organiser: object) -> GenomeLayout:
    """The gene layout of an `OrganiserSpec` (cached: specs are frozen and hashable)."""
    spec = organiser
    return GenomeLayout.build(
        spec.behaviours,  # type: ignore[attr-defined]
        zero_utility=spec.zero_utility,  # type: ignore[attr-defined]
        degree=spec.degree,  # type: ignore[attr-defined]
        n_sensors=N_SENSORS,
        rate_encoding=spec.rate_encoding,  # type: ignore[attr-defined]
        variable_scaling=spec.variable_scaling,  # type: ignore[attr-defined]
    )


@dataclass(frozen=True)
class OrganiserTables:
    """Per available behaviour: kernel id, utility slot (-1: fixed at zero), task flag."""

    layout: GenomeLayout
    behaviour_ids: np.ndarray  # (n_available,) int64
    utility_slots: np.ndarray  # (n_available,) int64
    is_task: np.ndarray  # (n_available,) bool

    @classmethod
    def from_layout(cls, layout: GenomeLayout) -> OrganiserTables:
        codes = layout.behaviours
        slots = [
            layout.utility_behaviours.index(c) if c in layout.utility_behaviours else -1
            for c in codes
        ]
        return cls(
            layout=layout,
            behaviour_ids=np.array([int(BEHAVIOURS[c].id) for c in codes], dtype=np.int64),
            utility_slots=np.array(slots, dtype=np.int64),
            is_task=np.array([BEHAVIOURS[c].is_task for c in codes], dtype=np.bool_),
        )
