"""The kernel-1 replay fixture: stored specs, chromosomes and exact results from before kernel 2.

`tests/fixtures/kernel1_replay.json` was written by this module on main at 234d502, before
`evaluation.kernel` existed, so its specs are full dumps of that day without the field, as the
database holds them. Each case is what an experiment stored then holds: the spec text, a
generation seed, chromosomes and their fitness and per-copy results, every float as
`float.hex` so the comparison is bit for bit. Regenerate only to add cases, and only with
`kernel: 1` added to each spec (`python -m tests.core.evaluation.kernel1_fixture`): the
existing results must come out unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from core.editions import first_edition_overrides, merge_overrides, second_edition_overrides
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "kernel1_replay.json"
PILLARS: dict[str, Any] = {
    "name": "pillars",
    "width_m": 0.8,
    "height_m": 0.6,
    "obstacles": [
        {"circle": {"center": (0.3, 0.3), "radius": 0.06}},
        {"circle": {"center": (0.55, 0.2), "radius": 0.03}},
        {"polygon": [(0.5, 0.4), (0.7, 0.45), (0.6, 0.55)]},
    ],
    "robot_starts": [(0.1, 0.1, 30.0), (0.7, 0.1, 120.0), (0.15, 0.5, -45.0)],
    "moving_obstacle_starts": [(0.4, 0.5, 0.0), (0.7, 0.3, 90.0)],
}
CASES: dict[str, dict[str, Any]] = {
    "default_quartet": {"evaluation": {"copies": 3, "steps": 600, "battery_life_s": 8.0}},
    "first_edition": merge_overrides(
        {"evaluation": {"copies": 3, "steps": 600, "battery_life_s": 6.0}},
        first_edition_overrides(),
    ),
    "drunkard_seeking": {
        "organiser": {"behaviours": ("B1.2", "B2.2", "B3.2", "B4.2")},
        "evaluation": {"copies": 2, "steps": 600, "battery_life_s": 6.0},
    },
    "all_degree3_normalised": {
        "organiser": {
            "behaviours": ("B1.1", "B2.3", "B3.1", "B4.2"),
            "degree": 3,
            "variable_scaling": "normalised",
            "rate_encoding": "log",
        },
        "evaluation": {"copies": 2, "steps": 400, "fitness_measure": "min"},
    },
    "pillars_arena": {
        "organiser": {"behaviours": ("B1.1", "B1.2", "B2.1", "B2.3", "B3.1")},
        "evaluation": {"copies": 3, "steps": 500, "moving_obstacles": 1},
        "arena": PILLARS,
    },
}
# The cases are second-edition specs (kernel 1 runs the first and second editions only): the
# second edition's model under each case's own fields, as the stored full dumps hold it.
CASES = {name: merge_overrides(second_edition_overrides(), case) for name, case in CASES.items()}
GENERATION_SEED = 2026


def wander_avoid(spec: ExperimentSpec) -> np.ndarray:
    """The spec's first task behaviour unless the front sensors see something, then its
    first avoiding one (B2.x); every other behaviour's utility -1."""
    layout = genome_layout(spec.organiser)
    codes = spec.organiser.behaviours
    task = next(c for c in codes if c.startswith("B1"))
    avoid = next((c for c in codes if c.startswith("B2")), None)
    genes = np.zeros(layout.n_genes)
    front = {f"S{k}" for k in range(6)}
    for gene in layout.genes:
        if gene.kind != "coefficient":
            continue
        if gene.monomial == "1":
            genes[gene.index] = {task: 0.5, avoid: 0.45}.get(gene.behaviour, -1.0)
        elif gene.behaviour == avoid and gene.monomial in front:
            genes[gene.index] = 1.5
    return genes


def chromosomes(spec: ExperimentSpec) -> np.ndarray:
    """Two random organisers (they die early) and three perturbed wander-and-avoid ones."""
    rng = np.random.default_rng(24)
    n_genes = genome_layout(spec.organiser).n_genes
    careful = wander_avoid(spec) + rng.normal(0.0, 0.05, size=(3, n_genes))
    return np.concatenate([rng.uniform(-1.0, 1.0, size=(2, n_genes)), careful])


def _hex(values: np.ndarray) -> list[Any]:
    return np.vectorize(lambda v: float(v).hex(), otypes=[object])(values).tolist()


def build(extra_fields: dict[str, Any] | None = None) -> dict[str, Any]:
    """The fixture's content; extra_fields are merged into every spec before it is validated."""
    cases = {}
    for name, user_spec in CASES.items():
        spec = ExperimentSpec.model_validate(merge_overrides(user_spec, extra_fields or {}))
        genes = chromosomes(spec)
        result = evaluate(spec, genes, GENERATION_SEED)
        cases[name] = {
            "spec": spec.model_dump(mode="json"),
            "generation_seed": GENERATION_SEED,
            "chromosomes": _hex(genes),
            "fitness": _hex(result.fitness),
            "copy_fitness": _hex(result.copy_fitness),
            "termination": result.termination.tolist(),
            "termination_step": result.termination_step.tolist(),
        }
    return {"written_at": "234d502", "cases": cases}


if __name__ == "__main__":
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.write_text(json.dumps(build(), sort_keys=True) + "\n")
    print(f"wrote {FIXTURE}")
