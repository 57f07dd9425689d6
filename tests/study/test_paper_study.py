"""`umevo study paper --budget reduced`: the committed report regenerates from one command,
its numbers come from the experiments the service stored, and a second run reuses them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core.study.plan import BUDGETS, StudyRun, study_plan
from server.cli.main import main
from server.storage import SqlStorage, sqlite_url_for
from server.storage.records import ExperimentStatus
from server.study.figures import FIGURE_NAMES
from server.study.report import DATA, REPORT, render_markdown

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "results" / "edition-2" / "reduced"

pytestmark = pytest.mark.slow


def main_runs(data: dict[str, object]) -> list[StudyRun]:
    """The study's main runs, under the search options its tuning study chose."""
    tuning = data.get("tuning")
    search = tuning["chosen_overrides"] if isinstance(tuning, dict) else None
    return study_plan(BUDGETS["reduced"], search)


def experiments_of_the_study(data: dict[str, object]) -> int:
    """Every experiment the study submits: tuning runs, main runs and seeded runs."""
    budget = BUDGETS["reduced"]
    tuning = data.get("tuning")
    tuning_runs = (
        sum(len(row["scores"]) for row in tuning["table"]) if isinstance(tuning, dict) else 0
    )
    return tuning_runs + len(main_runs(data)) + len(budget.seeded_seeds)


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """One reduced study, run with --check against the committed report: (data_dir, out)."""
    root = tmp_path_factory.mktemp("study")
    data_dir, out = root / "data", root / "out"
    second = ["study", "paper", "--budget", "reduced", "--edition", "2", "--data-dir",
              str(data_dir)]  # fmt: skip
    code = main([*second, "--out", str(COMMITTED), "--check"])
    assert code == 0, (
        "the reduced second edition no longer regenerates docs/results/edition-2/reduced "
        "(README.md, data.json); if the change is intended, run 'umevo study paper --budget "
        "reduced --edition 2' and commit it"
    )
    assert main([*second, "--out", str(out)]) == 0
    return data_dir, out


def test_committed_report_is_rendered_from_its_data(study: tuple[Path, Path]) -> None:
    data = json.loads((COMMITTED / DATA).read_text())
    assert (COMMITTED / REPORT).read_text() == render_markdown(data)
    for figure in FIGURE_NAMES:
        assert (COMMITTED / "figures" / figure).stat().st_size > 10_000


def test_report_numbers_are_the_stored_experiments(study: tuple[Path, Path]) -> None:
    data_dir, _ = study
    data = json.loads((COMMITTED / DATA).read_text())
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    try:
        plan = {run.key: run for run in main_runs(data)}
        assert set(data["runs"]) == set(plan)
        for key, numbers in data["runs"].items():
            experiment = storage.get_experiment(numbers["experiment_id"])
            assert experiment.status == ExperimentStatus.COMPLETED
            assert experiment.spec == plan[key].spec.model_dump(mode="json")
            history = storage.generation_history(experiment.id)
            assert len(history) == numbers["generations"] == plan[key].spec.ga.generations
            assert sum(g.evaluations for g in history) == numbers["evaluations"]
            best = storage.best_individual(experiment.id)
            assert best is not None
            assert (best.generation, best.index) == (
                numbers["best_generation"],
                numbers["best_index"],
            )
            assert (
                best.fitness == numbers["best_fitness"] == max(g.best or -np.inf for g in history)
            )
            assert numbers["final_generation_best"] == history[-1].best
            assert numbers["replay_reproduces_stored_fitness"] is True
        totals = data["totals"]
        assert totals["evaluations"] == sum(r["evaluations"] for r in data["runs"].values())
    finally:
        storage.close()


def test_running_the_study_again_reuses_its_experiments(study: tuple[Path, Path]) -> None:
    data_dir, out = study
    storage = SqlStorage.from_url(sqlite_url_for(data_dir))
    try:
        stored = storage.list_experiments(limit=1000)
        committed = json.loads((COMMITTED / DATA).read_text())
        assert stored.total == experiments_of_the_study(committed)
    finally:
        storage.close()
    again = json.loads((out / DATA).read_text())
    assert again == committed
    assert np.isfinite([r["validation"]["measure_i"] for r in again["runs"].values()]).all()
