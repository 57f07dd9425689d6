"""Configuration of the genetic algorithm (paper Section V-A, Table I).

`GAConfig` is an immutable pydantic model. Every field carries its bounds in `Field(...)` (so
they appear in the JSON schema) and a before-validator turns a bound violation into a message
that names the field, the value, the bound and the fix, e.g.
"ga.population_size=1 is below the minimum 2; raise it to at least 2".
"""

from __future__ import annotations

import math
from typing import Any, Self

import annotated_types
from pydantic import ConfigDict, Field, ValidationInfo, field_validator, model_validator

from core.fields import SpecModel

#: Largest chromosome length the GA accepts (guards against accidental huge allocations).
MAX_GENES = 100_000


class GAConfig(SpecModel):
    """Parameters of the generational GA; defaults follow Table I and Wahde (2008)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    population_size: int = Field(
        100, ge=2, le=10_000, description="N: chromosomes per generation (paper Table I: 100)."
    )
    generations: int = Field(
        500, ge=1, le=20_000, description="G: maximum number of generations (paper Table I: 500)."
    )
    tournament_size: int = Field(
        2,
        ge=2,
        le=100,
        description="Contestants per tournament, drawn without replacement (Wahde: 2).",
    )
    tournament_probability: float = Field(
        0.75,
        gt=0.5,
        le=1.0,
        description="p_tour: probability that the fittest remaining contestant wins (Wahde: "
        "0.7-0.8). 0.5 would remove all selection pressure from a size-2 tournament.",
    )
    crossover_probability: float = Field(
        0.7,
        ge=0.0,
        le=1.0,
        description="p_c: probability that a pair of parents undergoes single-point crossover.",
    )
    mutation_rate: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="p_mut: per-gene mutation probability; None means 1/n_genes (Wahde's "
        "rule of thumb: on average one mutated gene per chromosome).",
    )
    creep_probability: float = Field(
        0.8,
        ge=0.0,
        le=1.0,
        description="p_creep: probability that a mutation is a creep (small uniform step) "
        "rather than a redraw from the initial range.",
    )
    creep_size: float = Field(
        0.2,
        gt=0.0,
        le=1e6,
        description="c_r: width of the creep step; a creep adds U(-c_r/2, c_r/2) to the gene.",
    )
    init_range: float = Field(
        1.0,
        gt=0.0,
        le=1e6,
        description="Genes are initialised, and redrawn on mutation, uniformly in "
        "[-init_range, init_range].",
    )
    elitism: int = Field(
        1,
        ge=0,
        le=9_999,
        description="Number of best chromosomes copied unchanged to the next generation "
        "(paper: a single exact copy). Must be below population_size.",
    )
    fitness_threshold: float | None = Field(
        None,
        description="Stop as soon as the best fitness reaches this value (maximisation); "
        "None disables the threshold. Must be finite.",
    )

    @field_validator("*", mode="before")
    @classmethod
    def _check_bounds(cls, value: Any, info: ValidationInfo) -> Any:
        """Reject out-of-bound or non-finite numbers with a message that says how to fix them."""
        name = info.field_name
        if name is None or isinstance(value, bool) or not isinstance(value, int | float):
            return value
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"ga.{name}={value!r} is not a finite number; give a finite value")
        for bound in cls.model_fields[name].metadata:
            if isinstance(bound, annotated_types.Ge) and value < bound.ge:  # type: ignore[operator]
                raise ValueError(
                    f"ga.{name}={value!r} is below the minimum {bound.ge}; "
                    f"raise it to at least {bound.ge}"
                )
            if isinstance(bound, annotated_types.Gt) and value <= bound.gt:  # type: ignore[operator]
                raise ValueError(
                    f"ga.{name}={value!r} must be greater than {bound.gt}; "
                    f"raise it above {bound.gt}"
                )
            if isinstance(bound, annotated_types.Le) and value > bound.le:  # type: ignore[operator]
                raise ValueError(
                    f"ga.{name}={value!r} exceeds the limit {bound.le}; lower it to at most "
                    f"{bound.le}"
                )
        return value

    @model_validator(mode="after")
    def _check_against_population(self) -> Self:
        """Elites and tournament contestants must fit in the population."""
        n = self.population_size
        if self.elitism >= n:
            raise ValueError(
                f"ga.elitism={self.elitism} must be below ga.population_size={n} so that at "
                f"least one offspring is bred; lower elitism to at most {n - 1}"
            )
        if self.tournament_size > n:
            raise ValueError(
                f"ga.tournament_size={self.tournament_size} exceeds ga.population_size={n} "
                f"(contestants are distinct); lower tournament_size to at most {n}"
            )
        return self

    def resolved_mutation_rate(self, n_genes: int) -> float:
        """The per-gene mutation probability for chromosomes of `n_genes` genes."""
        if n_genes < 1:
            raise ValueError(f"n_genes={n_genes} must be at least 1")
        return self.mutation_rate if self.mutation_rate is not None else 1.0 / n_genes
