"""The paper study as data: which experiments to run, at which budget.

`study_plan(budget)` lists every run of `umevo study paper`: the basic quartet with both
fitness measures (Sect. VI), the 16 combinations of behaviour versions (Sect. VI-A), and the
scaling runs the paper's outline announces (more behaviours at once; degree P = 1, 2, 3).
A run is a plain `ExperimentSpec`; its `key` names it in the report and makes resubmission
idempotent.

Two editions: `budget_for(name, 1)` is the first edition exactly (its seeds, its model through
`first_edition_model()`, the GA's defaults, the reported organiser its run's stored best);
`budget_for(name, 2)` the second (more seeds, today's model, the search options the tuning
study chose, passed to `study_plan` as `search`, selection of the reported organiser, the
re-tuned baseline and the seeded runs).
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from core.behaviours.registry import BEHAVIOURS
from core.editions import edition_overrides as model_edition_overrides
from core.spec import ExperimentSpec
from core.study.budgets import BUDGETS as BUDGETS
from core.study.budgets import DEFAULT_EDITION as DEFAULT_EDITION
from core.study.budgets import EDITIONS as EDITIONS
from core.study.budgets import FIRST_EDITION_BUDGETS as FIRST_EDITION_BUDGETS
from core.study.budgets import Budget as Budget
from core.study.budgets import BudgetName as BudgetName
from core.study.budgets import Edition as Edition
from core.study.budgets import TuningBudget as TuningBudget
from core.study.budgets import budget_for as budget_for

Group = Literal["basic", "generality", "scaling", "seeded", "tuning", "search"]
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


def first_edition_model() -> dict[str, Any]:
    """Spec overrides that restore the first edition's model (nested, as in a spec).

    The model's own module provides them once it has second-edition behaviour; until then
    today's model is the first edition's and there is nothing to override.
    """
    try:
        from core.editions import first_edition_overrides
    except ImportError:
        return {}
    return dict(first_edition_overrides())


def nested(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """{'ga.init_range': 3.0} -> {'ga': {'init_range': 3.0}}; nested mappings pass through."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        *path, last = key.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        if isinstance(value, Mapping):
            node[last] = merged(node.get(last, {}), nested(value))
        else:
            node[last] = value
    return out


def merged(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """A deep merge: `extra`'s leaves replace `base`'s."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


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
        return f"umevo-study:{self.key}:{spec_digest(self.spec)}"


def spec_digest(spec: ExperimentSpec) -> str:
    """16 hex digits of the SHA-256 of the spec's full dump (sorted keys).

    A spec on kernel 1 is digested without `evaluation.kernel`: its runs were submitted
    before the field existed, under keys of the dump without it (migration 0009 then wrote
    `kernel: 1` into their stored specs), so an interrupted study still finds them."""
    dump = spec.model_dump(mode="json")
    if dump["evaluation"].get("kernel") == 1:
        del dump["evaluation"]["kernel"]
    return hashlib.sha256(json.dumps(dump, sort_keys=True).encode()).hexdigest()[:16]


#: The rollout kernel each edition's runs ran on (`evaluation.kernel`, docs/PERFORMANCE.md):
#: both editions predate kernel 2, and their kept results are kernel 1's; the third edition's
#: runs are new, on kernel 2 (the default).
EDITION_KERNEL: dict[int, int] = {1: 1, 2: 1, 3: 2}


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
    overrides: Mapping[str, Any] | None = None,
) -> ExperimentSpec:
    """A run's spec; `overrides` (nested or dotted keys) go on top of the budget's values."""
    base = {
        "name": name,
        "seed": seed,
        "organiser": {"behaviours": list(behaviours), "degree": degree},
        "evaluation": {
            "copies": budget.copies,
            "steps": budget.steps,
            "battery_life_s": budget.battery_life_s,
            "fitness_measure": MEASURES[measure],
            "kernel": EDITION_KERNEL[budget.edition],
        },
        "ga": {"population_size": budget.population, "generations": generations},
    }
    # Each edition of the study pins its edition of the model (core.editions; the model's
    # defaults are the third edition's since): its runs stay bit for bit what they were.
    base = merged(base, model_edition_overrides(budget.edition))
    return ExperimentSpec.model_validate(merged(base, nested(overrides or {})))


def edition_overrides(budget: Budget, search: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What an edition puts on top of every run: the first edition's model (edition 1), or
    the search options the tuning study chose (edition 2; none given: the GA's defaults)."""
    if budget.edition == 1:
        return first_edition_model()
    return nested(search or {})


def study_plan(budget: Budget, search: Mapping[str, Any] | None = None) -> list[StudyRun]:
    """Every run of the paper study, in submission order (basic first).

    `search`: the GA options of the second edition (from the tuning study), ignored by the
    first edition.
    """
    runs: list[StudyRun] = []
    overrides = edition_overrides(budget, search)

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
        spec = make_spec(budget, name, behaviours, generations, seed, measure, degree, overrides)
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


def seeding_supported() -> bool:
    """Whether the GA takes initial chromosomes (the spec field ga.initial_chromosomes)."""
    from core.ga.config import GAConfig

    return "initial_chromosomes" in GAConfig.model_fields


def seeded_plan(
    budget: Budget, chromosome: Any, search: Mapping[str, Any] | None = None
) -> list[StudyRun]:
    """The basic measure-I run with `chromosome` (the hand-coded organiser) in generation 0,
    one run per seeded seed; none where the GA cannot be seeded (see `seeding_supported`)."""
    if not budget.seeded_seeds or not seeding_supported():
        return []
    overrides = merged(
        edition_overrides(budget, search),
        {"ga": {"initial_chromosomes": [[float(g) for g in chromosome]]}},
    )
    runs = []
    for seed in budget.seeded_seeds:
        key = f"seeded/I/seed-{seed}"
        spec = make_spec(
            budget, f"study-{budget.name}/{key}", QUARTET, budget.basic_generations, seed,
            overrides=overrides,
        )  # fmt: skip
        runs.append(StudyRun(key, "seeded", "I", QUARTET, 2, seed, spec))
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
