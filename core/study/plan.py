"""The paper study as data: which experiments to run, at which budget.

`study_plan(budget)` lists every run of `umevo study paper`: the basic quartet with both
fitness measures (Sect. VI), the 16 combinations of behaviour versions (Sect. VI-A), and the
scaling runs the paper's outline announces (more behaviours at once; degree P = 1, 2, 3).
A run is a plain `ExperimentSpec`; its `key` names it in the report and makes resubmission
idempotent.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any, Literal

from core.behaviours.registry import BEHAVIOURS
from core.spec import ExperimentSpec

BudgetName = Literal["reduced", "full"]
Group = Literal["basic", "generality", "scaling"]
Measure = Literal["I", "II"]

QUARTET: tuple[str, ...] = ("B1.1", "B2.1", "B3.1", "B4.1")
MEASURES: dict[Measure, str] = {"I": "sum", "II": "min"}
#: The behaviour sets of the scaling runs, by how many behaviours the organiser arbitrates.
SCALING_SETS: dict[int, tuple[str, ...]] = {
    4: QUARTET,
    6: ("B1.1", "B2.1", "B2.2", "B3.1", "B4.1", "B4.2"),
    8: ("B1.1", "B1.2", "B2.1", "B2.2", "B3.1", "B3.2", "B4.1", "B4.2"),
}
SCALING_DEGREES: tuple[int, ...] = (1, 2, 3)
FAMILIES: tuple[str, ...] = ("wander", "avoid", "charge", "scout")


@dataclass(frozen=True)
class Budget:
    """How much of the study to run; `full` is the paper's Table I."""

    name: BudgetName
    population: int
    copies: int
    steps: int
    battery_life_s: float
    basic_generations: int
    basic_seeds: tuple[int, ...]
    generality_generations: int
    generality_seeds: tuple[int, ...]
    validation_episodes: int
    random_organisers: int

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "population": self.population,
            "copies": self.copies,
            "steps": self.steps,
            "battery_life_s": self.battery_life_s,
            "basic_generations": self.basic_generations,
            "basic_seeds": list(self.basic_seeds),
            "generality_generations": self.generality_generations,
            "generality_seeds": list(self.generality_seeds),
            "validation_episodes": self.validation_episodes,
            "random_organisers": self.random_organisers,
        }


BUDGETS: dict[BudgetName, Budget] = {
    # Table I (N = 100, G = 500, N_e = 5, T = 2000, dt = 20 ms); 200 generations for VI-A.
    "full": Budget(
        name="full",
        population=100,
        copies=5,
        steps=2000,
        battery_life_s=20.0,
        basic_generations=500,
        basic_seeds=(1, 2, 3, 4, 5),
        generality_generations=200,
        generality_seeds=(1, 2),
        validation_episodes=20,
        random_organisers=100,
    ),
    # A few minutes on two cores: the same study, shorter runs. The battery lasts 8 s of the
    # 20 s evaluation, so charging is still needed to survive.
    "reduced": Budget(
        name="reduced",
        population=30,
        copies=3,
        steps=1000,
        battery_life_s=8.0,
        basic_generations=40,
        basic_seeds=(1, 2),
        generality_generations=15,
        generality_seeds=(1, 2),
        validation_episodes=8,
        random_organisers=30,
    ),
}


@dataclass(frozen=True)
class StudyRun:
    """One experiment of the study."""

    key: str  # e.g. "basic/I/seed-1", unique within the study
    group: Group
    measure: Measure
    behaviours: tuple[str, ...]
    degree: int
    seed: int
    spec: ExperimentSpec

    @property
    def config(self) -> str:
        """The run's configuration without its seed: runs differing only by seed share it."""
        return self.key.rsplit("/", 1)[0]

    def idempotency_key(self) -> str:
        """Changes whenever the spec does, so an edited plan never reuses a stale run."""
        digest = hashlib.sha256(
            json.dumps(self.spec.model_dump(mode="json"), sort_keys=True).encode()
        ).hexdigest()
        return f"umevo-study:{self.key}:{digest[:16]}"


def combination_code(behaviours: tuple[str, ...]) -> str:
    """'B1.1/B2.1/B3.1/B4.1' -> '1111'-style version digits, e.g. '1212'."""
    return "".join(code.split(".")[1] for code in behaviours)


def generality_combinations() -> list[tuple[str, ...]]:
    """All 16 quartets with one version (x.1 or x.2) of each of the four behaviours."""
    versions = [[f"B{k}.1", f"B{k}.2"] for k in range(1, 5)]
    return [tuple(combo) for combo in itertools.product(*versions)]


def make_spec(
    budget: Budget,
    name: str,
    behaviours: tuple[str, ...],
    generations: int,
    seed: int,
    measure: Measure = "I",
    degree: int = 2,
) -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {
            "name": name,
            "seed": seed,
            "organiser": {"behaviours": list(behaviours), "degree": degree},
            "evaluation": {
                "copies": budget.copies,
                "steps": budget.steps,
                "battery_life_s": budget.battery_life_s,
                "fitness_measure": MEASURES[measure],
            },
            "ga": {"population_size": budget.population, "generations": generations},
        }
    )


def study_plan(budget: Budget) -> list[StudyRun]:
    """Every run of the paper study, in submission order (basic first)."""
    runs: list[StudyRun] = []

    def add(
        key: str,
        group: Group,
        behaviours: tuple[str, ...],
        generations: int,
        seed: int,
        measure: Measure = "I",
        degree: int = 2,
    ) -> None:
        name = f"study-{budget.name}/{key}"
        spec = make_spec(budget, name, behaviours, generations, seed, measure, degree)
        runs.append(StudyRun(key, group, measure, behaviours, degree, seed, spec))

    for measure in MEASURES:
        for seed in budget.basic_seeds:
            add(
                f"basic/{measure}/seed-{seed}",
                "basic",
                QUARTET,
                budget.basic_generations,
                seed,
                measure,
            )
    generations = budget.generality_generations
    for combo in generality_combinations():
        for seed in budget.generality_seeds:
            add(
                f"generality/{combination_code(combo)}/seed-{seed}",
                "generality",
                combo,
                generations,
                seed,
            )
    # The quartet at P = 2 is the generality run '1111'; scaling adds the rest.
    for size, behaviours in SCALING_SETS.items():
        if size == len(QUARTET):
            continue
        for seed in budget.generality_seeds:
            add(f"scaling/behaviours-{size}/seed-{seed}", "scaling", behaviours, generations, seed)
    for degree in SCALING_DEGREES:
        if degree == 2:
            continue
        for seed in budget.generality_seeds:
            add(
                f"scaling/degree-{degree}/seed-{seed}",
                "scaling",
                QUARTET,
                generations,
                seed,
                degree=degree,
            )
    keys = [run.key for run in runs]
    assert len(set(keys)) == len(keys), "study run keys must be unique"
    return runs


def scaling_configs() -> list[tuple[str, str, int, int]]:
    """(label, config, n_behaviours, degree) rows of the scaling table, the quartet included."""
    quartet = f"generality/{combination_code(QUARTET)}"
    rows = [
        (f"{n} behaviours, P = 2", quartet if n == 4 else f"scaling/behaviours-{n}", n, 2)
        for n in SCALING_SETS
    ]
    rows += [
        (f"4 behaviours, P = {p}", quartet if p == 2 else f"scaling/degree-{p}", 4, p)
        for p in SCALING_DEGREES
        if p != 2
    ]
    return rows


def family_of(code: str) -> str:
    return BEHAVIOURS[code].family
