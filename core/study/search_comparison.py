"""The GA against CMA-ES at equal evaluations (issue 23, item 3): the CMA-ES run that matches
a run of the study.

The matching run keeps everything a GA run's fitness depends on except the search: the seed
(so generation g is evaluated on the same environments, `core.rng.generation_seed`), the
organiser and its layout, the evaluation, the behaviours and the arena, and
`ga.population_size` x `ga.generations` evaluations. `ga.init_range` and
`ga.abstract_init_range` carry over as CMA-ES's gene scales; the GA's operators are unused.
`search_comparison_plan(budget)`: the third edition's comparison (full: 10 seeds x 1000
generations, every 50th generation's best-so-far chromosome scored on selection environments;
`core.study.budgets.SearchComparisonBudget`): for each seed a GA run of the basic quartet,
measure I, under the study's search options ("search/ga/I/seed-S") and its CMA-ES match
("search/cma-es/I/seed-S"), so the comparison is paired by seed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from core.spec import ExperimentSpec
from core.study.budgets import Budget
from core.study.plan import QUARTET, StudyRun, edition_overrides, make_spec

#: Prefix of the matching runs' keys: "search/cma-es/<the GA run's key>".
KEY_PREFIX = "search/cma-es"
#: The configurations of the third edition's comparison (keys "<config>/seed-S").
GA_CONFIG = "search/ga/I"
CMA_CONFIG = "search/cma-es/I"
ARMS = {"ga": GA_CONFIG, "cma-es": CMA_CONFIG}


def cma_spec_for(ga_spec: ExperimentSpec, cma: Mapping[str, Any] | None = None) -> ExperimentSpec:
    """The CMA-ES spec matching `ga_spec` at equal evaluations (module docstring); `cma`
    sets `search.cma` (defaults otherwise). ValueError for a GA run seeded with chromosomes,
    which CMA-ES cannot start from."""
    if ga_spec.search.algorithm != "ga":
        raise ValueError(f"{ga_spec.name!r} is searched by {ga_spec.search.algorithm}, not the GA")
    if ga_spec.ga.initial_chromosomes:
        raise ValueError(
            f"{ga_spec.name!r} seeds ga.initial_chromosomes; CMA-ES starts from one mean, so "
            "compare it on an unseeded GA run"
        )
    data = ga_spec.model_dump(mode="json")
    data["name"] = f"{ga_spec.name}/cma-es"[:120]
    data["search"] = {"algorithm": "cma-es", "cma": dict(cma or {})}
    spec = ExperimentSpec.model_validate(data)
    assert spec.robot_steps() == ga_spec.robot_steps()  # equal evaluations, by construction
    return spec


def cma_run_for(run: StudyRun, cma: Mapping[str, Any] | None = None) -> StudyRun:
    """The study run `run` searched by CMA-ES instead, under key "search/cma-es/<key>"."""
    return StudyRun(
        key=f"{KEY_PREFIX}/{run.key}",
        group=run.group,
        measure=run.measure,
        behaviours=run.behaviours,
        degree=run.degree,
        seed=run.seed,
        spec=cma_spec_for(run.spec, cma),
    )


def search_comparison_plan(
    budget: Budget, search: Mapping[str, Any] | None = None
) -> list[StudyRun]:
    """The GA and CMA-ES arms of the budget's comparison, seed by seed (GA first); none where
    the budget has no comparison. `search`: the GA options of the study's runs."""
    comparison = budget.search_comparison
    if comparison is None:
        return []
    overrides = edition_overrides(budget, search)
    runs = []
    for seed in comparison.seeds:
        key = f"{GA_CONFIG}/seed-{seed}"
        spec = make_spec(
            budget, f"study-{budget.name}/{key}", QUARTET, comparison.generations, seed,
            overrides=overrides,
        )  # fmt: skip
        ga = StudyRun(key, "search", "I", QUARTET, 2, seed, spec)
        cma_key = f"{CMA_CONFIG}/seed-{seed}"
        cma_data = cma_spec_for(spec).model_dump(mode="json")
        cma_data["name"] = f"study-{budget.name}/{cma_key}"
        cma_spec = ExperimentSpec.model_validate(cma_data)
        cma = StudyRun(cma_key, "search", "I", QUARTET, 2, seed, cma_spec)
        runs += [ga, cma]
    return runs
