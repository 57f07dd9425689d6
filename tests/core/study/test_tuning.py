"""The tuning study: search settings as spec overrides, run on the tuning seed block."""

from __future__ import annotations

import numpy as np

from core.ga.config import GAConfig
from core.spec import OrganiserSpec
from core.study.environments import MAX_RUN_SEED, tuning_run_seed
from core.study.plan import BUDGETS
from core.study.tuning import (
    FIRST_EDITION,
    GRIDS,
    SearchSetting,
    TuningRow,
    available,
    chosen,
    interval,
    missing_fields,
    tuning_plan,
)


def test_missing_fields_names_exactly_the_fields_the_spec_lacks() -> None:
    assert missing_fields({"ga.init_range": 3.0, "organiser.degree": 2}) == []
    assert missing_fields({"ga.no_such_option": 1, "nowhere.x": 1}) == [
        "ga.no_such_option",
        "nowhere.x",
    ]


def test_every_grid_keeps_the_first_edition_and_skips_settings_this_spec_cannot_express() -> None:
    for grid in GRIDS.values():
        kept, skipped = available(grid)
        assert kept[0] == FIRST_EDITION or kept[0].overrides == {}
        assert {s.name for s in kept} | {s["setting"] for s in skipped} == {s.name for s in grid}
        for s in skipped:
            assert (
                s["missing_fields"]
                and missing_fields(next(g for g in grid if g.name == s["setting"]).overrides)
                == s["missing_fields"]
            )
    names = set(GAConfig.model_fields) | {f"o.{f}" for f in OrganiserSpec.model_fields}
    if "mutation" in names and "o.variable_scaling" in names and "o.rate_encoding" in names:
        assert len(available(GRIDS["small"])[0]) == len(GRIDS["small"])


def test_tuning_runs_share_seeds_across_settings_from_a_block_no_study_run_uses() -> None:
    budget = BUDGETS["reduced"]
    assert budget.tuning is not None
    settings = [FIRST_EDITION, SearchSetting("init-3", {"ga.init_range": 3.0})]
    runs = tuning_plan(budget, settings)
    assert len(runs) == 2 * budget.tuning.seeds
    by_setting = {s.name: [r for r in runs if r.config == f"tuning/{s.name}"] for s in settings}
    seeds = [[r.seed for r in rs] for rs in by_setting.values()]
    assert seeds[0] == seeds[1] == [tuning_run_seed(k) for k in range(budget.tuning.seeds)]
    assert min(r.seed for r in runs) > MAX_RUN_SEED
    for r in runs:
        assert r.spec.ga.population_size == budget.tuning.population
        assert r.spec.ga.generations == budget.tuning.generations
    assert {r.spec.ga.init_range for r in by_setting["init-3"]} == {3.0}
    assert {r.spec.ga.init_range for r in by_setting["first-edition"]} == {1.0}


def test_the_chosen_setting_has_the_best_mean_and_the_earlier_wins_a_tie() -> None:
    a, b, c = (SearchSetting(n, {}) for n in "abc")
    rows = [
        TuningRow(a, (1, 2), (1.0, 3.0)),
        TuningRow(b, (1, 2), (2.0, 2.0)),
        TuningRow(c, (1, 2), (0.0, 1.0)),
    ]
    assert chosen(rows).setting.name == "a"
    assert chosen([rows[2], rows[1]]).setting.name == "b"
    described = rows[0].describe()
    assert described["mean"] == 2.0 and described["scores"] == [1.0, 3.0]


def test_the_interval_of_the_mean_is_reproducible_and_contains_the_mean() -> None:
    values = [1.0, 4.0, 2.5, 3.0]
    low, high = interval(values)
    assert low <= np.mean(values) <= high and low < high
    assert interval(values) == (low, high)
    assert interval([2.0]) == (2.0, 2.0)
