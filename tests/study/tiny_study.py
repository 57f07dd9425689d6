"""The second edition's study at a tiny budget, run once per session with its runs kept
(`--keep-runs`): the runs of every phase and their report, for the tests of what a study
records (test_study_second_edition) and of finishing one from its kept runs (test_run_cache)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from core.study import plan
from core.study.budgets import TuningBudget
from server.cli.main import main

# every phase (tuning, basic, generality, seeded), as few runs as that takes
TINY = replace(
    plan.BUDGETS["reduced"],
    population=4,
    copies=2,
    steps=60,
    battery_life_s=1.0,
    basic_generations=5,
    basic_seeds=(1, 2),
    generality_generations=2,
    generality_seeds=(1,),
    validation_episodes=2,
    random_organisers=4,
    selection_candidates=3,
    selection_generations=2,
    selection_episodes=2,
    baseline_tuning_episodes=1,
    seeded_seeds=(1,),
    reach_every=2,
    tuning=TuningBudget(
        population=4, generations=2, seeds=2, grid="small", selection_episodes=1, score_episodes=1
    ),
)
#: `umevo study paper` with TINY as the second edition's reduced budget, without --data-dir and
#: --out
ARGS = ("study", "paper", "--budget", "reduced", "--edition", "2")


@dataclass(frozen=True)
class TinyStudy:
    data_dir: Path  # the embedded server's database: every run of the study, completed
    out: Path  # its report, with every completed run in out/runs/


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory: pytest.TempPathFactory) -> TinyStudy:
    root = tmp_path_factory.mktemp("tiny-study")
    study = TinyStudy(data_dir=root / "data", out=root / "out")
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(plan.BUDGETS, "reduced", TINY)
        args = [*ARGS, "--keep-runs", "--data-dir", str(study.data_dir), "--out", str(study.out)]
        assert main(args) == 0
    return study
