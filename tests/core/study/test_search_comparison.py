"""The CMA-ES run matching a GA run of the study: equal evaluations, the same environments and
organiser, only the search differs."""

from __future__ import annotations

import numpy as np
import pytest

from core.rng import generation_seed
from core.search.cma_es import covariance
from core.study.plan import budget_for, study_plan
from core.study.search_comparison import cma_run_for, cma_spec_for


def basic_run():
    runs = study_plan(budget_for("reduced", 2))
    return next(r for r in runs if r.key.startswith("basic/I/"))


def test_the_matching_cma_run_has_the_ga_runs_evaluations_environments_and_layout() -> None:
    run = basic_run()
    matched = cma_run_for(run, {"sigma0": 0.3})
    ga, cma = run.spec, matched.spec
    assert matched.key == f"search/cma-es/{run.key}" and matched.seed == run.seed
    assert cma.search.algorithm == "cma-es" and cma.search.cma.sigma0 == 0.3
    assert cma.robot_steps() == ga.robot_steps()
    assert (cma.ga.population_size, cma.ga.generations) == (
        ga.ga.population_size,
        ga.ga.generations,
    )
    assert [generation_seed(cma.seed, g) for g in range(5)] == [
        generation_seed(ga.seed, g) for g in range(5)
    ]
    for section in ("organiser", "evaluation", "behaviour", "arena", "seed"):
        assert getattr(cma, section) == getattr(ga, section), section
    assert covariance(cma) == "separable"  # the quartet's 282 genes
    assert np.isclose(cma.ga.init_range, ga.ga.init_range)


def test_a_seeded_or_non_ga_run_has_no_matching_cma_run() -> None:
    run = basic_run()
    seeded = run.spec.model_copy(
        update={"ga": run.spec.ga.model_copy(update={"initial_chromosomes": ((0.0,) * 282,)})}
    )
    with pytest.raises(ValueError, match="initial_chromosomes"):
        cma_spec_for(seeded)
    with pytest.raises(ValueError, match="not the GA"):
        cma_spec_for(cma_spec_for(run.spec))
