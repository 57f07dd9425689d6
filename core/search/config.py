"""Which search evolves a spec's organisers: the paper's GA (the default) or CMA-ES.

`SearchSpec` is the spec's `search` section. The population size, the number of generations
and the fitness threshold stay in `ga` for either search (`ga.population_size`,
`ga.generations`, `ga.fitness_threshold`), so every count the service keeps (robot-steps,
progress, extension) means the same under both; `ga.init_range` and `ga.abstract_init_range`
give each gene its scale under both (docs/MODEL.md, "Second search: CMA-ES").
"""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field

from core.fields import SpecModel

#: Under ``covariance: auto``, layouts of at most this many genes get the full covariance
#: matrix and larger ones the separable (diagonal) one (docs/MODEL.md gives the reason).
FULL_COVARIANCE_AUTO_MAX_GENES = 100
#: ``covariance: full`` is refused above this many genes: the stored state holds n^2 floats
#: (2 MB at 500 genes) and every generation's eigendecomposition costs n^3.
FULL_COVARIANCE_MAX_GENES = 500

Algorithm = Literal["ga", "cma-es"]
Covariance = Literal["auto", "full", "separable"]


class CMAConfig(SpecModel):
    """CMA-ES's own settings (the `cma` package's `CMAEvolutionStrategy`)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    sigma0: float = Field(
        default=0.5,
        gt=0.0,
        le=10.0,
        description="initial step size, in units of each gene's initial half-width (a "
        "quarter of the initial interval's width by default)",
    )
    bound: float = Field(
        default=20.0,
        ge=1.0,
        le=1000.0,
        description="genes are kept within bound half-widths of their initial interval's "
        "centre (cma's BoundTransform); 20 holds every gene of the hand-coded organiser",
    )
    covariance: Covariance = Field(
        default="auto",
        description="'full' CMA-ES, 'separable' (sep-CMA, a diagonal covariance), or 'auto': "
        f"full up to {FULL_COVARIANCE_AUTO_MAX_GENES} genes, separable above",
    )


class SearchSpec(SpecModel):
    """The search: `algorithm` picks it; `cma` configures CMA-ES (unused by the GA)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    algorithm: Algorithm = Field(
        default="ga",
        description="'ga': the paper's genetic algorithm (section ga); 'cma-es': CMA-ES from "
        "the cma package, with ga.population_size, ga.generations, ga.fitness_threshold",
    )
    cma: CMAConfig = Field(default_factory=CMAConfig)


def is_default_search(search: SearchSpec) -> bool:
    """Whether `search` is the paper's GA with nothing else set: such a spec's dump leaves
    the section out, so every spec written before it existed dumps (and digests) as before."""
    return search == SearchSpec()
