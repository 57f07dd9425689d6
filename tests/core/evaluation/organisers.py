"""Hand-built organisers for the model tests: chromosomes set gene by gene, in open space."""

from __future__ import annotations

from typing import Any

import numpy as np

from core.evaluation.organiser import genome_layout
from core.sim.arena import Arena
from core.spec import ExperimentSpec

# A 5 m walled square with one robot in its centre: nothing is hit within a few seconds.
OPEN_SPACE = Arena(width_m=5.0, height_m=5.0, robot_starts=((2.5, 2.5, 0.0),))


def open_space_spec(behaviours: list[str], steps: int, **evaluation: Any) -> ExperimentSpec:
    """One copy of a degree-1 organiser of these behaviours in OPEN_SPACE."""
    return ExperimentSpec(
        organiser={"behaviours": behaviours, "degree": 1},
        evaluation={"copies": 1, "steps": steps, "battery_life_s": 20.0, **evaluation},
        arena=OPEN_SPACE,
    )


def chromosome(spec: ExperimentSpec, genes: dict[tuple[str, str], float]) -> np.ndarray:
    """Genes by (behaviour, name): name is a monomial ("1", "E", "x[B1.1]") or "b1".."b3";
    every other gene is 0, so e.g. {("B1.1", "1"): -1.0} makes U[B1.1] = -1."""
    layout = genome_layout(spec.organiser)
    out = np.zeros(layout.n_genes)
    for gene in layout.genes:
        name = gene.monomial if gene.kind == "coefficient" else f"b{gene.b_index}"
        if (gene.behaviour, name) in genes:
            out[gene.index] = genes.pop((gene.behaviour, name))
    if genes:
        raise KeyError(f"no such genes in this layout: {sorted(genes)}")
    return out


def alternating(spec: ExperimentSpec, first: str) -> np.ndarray:
    """`first` wins exactly when it is not active: it alternates step by step with the
    zero-utility behaviour (U = 0.5 + x, x = -1 while active: eq. 9 with b1 = -1, b2 = 0)."""
    return chromosome(spec, {(first, "1"): 0.5, (first, f"x[{first}]"): 1.0, (first, "b1"): -1.0})
