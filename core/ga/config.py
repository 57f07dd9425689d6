"""Configuration of the genetic algorithm (paper Section V-A, Table I).

`GAConfig` is an immutable pydantic model. Every field carries its bounds in `Field(...)` (so
they appear in the JSON schema) and a before-validator turns a bound violation into a message
that names the field, the value, the bound and the fix, e.g.
"ga.population_size=1 is below the minimum 2; raise it to at least 2".
"""

from __future__ import annotations

import math
from typing import Any, Literal, Self

import annotated_types
import numpy as np
from pydantic import ConfigDict, Field, ValidationInfo, field_validator, model_validator

from core.fields import SpecModel

#: Largest chromosome length the GA accepts (guards against accidental huge allocations).
MAX_GENES = 100_000
#: Largest number of genes all `initial_chromosomes` may hold together (bounds a spec's size).
MAX_SEEDED_GENES = 1_000_000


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
    mutation: Literal["creep", "gaussian"] = Field(
        "creep",
        description="Mutation step: 'creep' adds U(-c_r/2, c_r/2) (first edition); 'gaussian' "
        "adds N(0, (mutation_sigma * scale)^2), scale being the gene's initial half-width. "
        "Either way a mutation is a step with probability creep_probability, else a redraw.",
    )
    mutation_sigma: float = Field(
        0.1,
        gt=0.0,
        le=100.0,
        description="sigma of the 'gaussian' mutation, in units of each gene's initial "
        "half-width (init_range for coefficients); unused by 'creep'.",
    )
    init_range: float = Field(
        1.0,
        gt=0.0,
        le=1e6,
        description="Coefficient genes (and, unless abstract_init_range is set, every gene) "
        "are initialised, and redrawn on mutation, uniformly in [-init_range, init_range].",
    )
    abstract_init_range: float | None = Field(
        None,
        gt=0.0,
        le=1e6,
        description="Initial half-width of the abstract-variable constants b1, b2 (and b3 "
        "under organiser.rate_encoding='linear'); None means init_range (first edition).",
    )
    initial_chromosomes: tuple[tuple[float, ...], ...] = Field(
        (),
        max_length=10_000,
        description="Chromosomes that replace the first rows of generation 0 (e.g. a hand-coded "
        "organiser); at most population_size of them, each n_genes finite genes. The rest of "
        "generation 0 is random as without them.",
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

    @field_validator("initial_chromosomes", mode="before")
    @classmethod
    def _check_chromosomes(cls, value: Any) -> Any:
        """Each seeded chromosome is a non-empty list of finite numbers, all of one length."""
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, list | tuple):
            return value
        value = [row.tolist() if isinstance(row, np.ndarray) else row for row in value]
        lengths = set()
        for i, row in enumerate(value):
            if not isinstance(row, list | tuple) or not 1 <= len(row) <= MAX_GENES:
                raise ValueError(
                    f"ga.initial_chromosomes[{i}] must be a list of 1 to {MAX_GENES} genes; "
                    "give each chromosome as a list of numbers"
                )
            for j, gene in enumerate(row):
                number = isinstance(gene, int | float) and not isinstance(gene, bool)
                if not number or not math.isfinite(gene):
                    raise ValueError(
                        f"ga.initial_chromosomes[{i}][{j}]={gene!r} is not a finite number; "
                        "give finite genes"
                    )
            lengths.add(len(row))
        if sum(len(row) for row in value) > MAX_SEEDED_GENES:
            raise ValueError(
                f"ga.initial_chromosomes hold more than {MAX_SEEDED_GENES} genes in all; "
                "seed fewer chromosomes"
            )
        if len(lengths) > 1:
            raise ValueError(
                f"ga.initial_chromosomes have different lengths {sorted(lengths)}; each must "
                "have the organiser's n_genes genes"
            )
        return value

    @model_validator(mode="after")
    def _check_against_population(self) -> Self:
        """Elites, tournament contestants and seeded chromosomes must fit in the population."""
        n = self.population_size
        if len(self.initial_chromosomes) > n:
            raise ValueError(
                f"ga.initial_chromosomes holds {len(self.initial_chromosomes)} chromosomes, "
                f"more than ga.population_size={n}; give at most {n}"
            )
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
