"""Completed study runs kept in the report folder (`server.study.run_cache`): a study
interrupted after some runs and finished on a fresh server gives the same report, byte for
byte; a file written for another spec is ignored and named; a torn file is an error naming it."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from core.study import plan
from core.study.selection import Candidate
from server.cli.main import main
from server.study.report import DATA, REPORT
from server.study.run_cache import RUNS, RunCache, file_name
from server.study.runner import FetchPlan, RunResult, StudyError
from tests.study.tiny_study import ARGS, TINY, TinyStudy

FETCH = FetchPlan(candidates=3, candidate_generations=2, sample_every=2, generation0=True)


def _result(run: plan.StudyRun) -> RunResult:
    rng = np.random.default_rng(7)
    genes = 5
    chromosomes = rng.normal(size=(3, genes))
    return RunResult(
        run=run,
        experiment_id="exp-0123",
        best=rng.normal(size=500),  # the full budget's history length
        mean=rng.normal(size=500),
        minimum=rng.normal(size=500),
        evaluations=1234,
        best_fitness=float(chromosomes[0, 0]),
        best_generation=3,
        best_index=1,
        best_generation_seed=987654321,
        best_chromosome=chromosomes[0].copy(),
        best_copy_fitness=rng.normal(size=2),
        best_termination=("battery", "steps"),
        started_at="2026-12-16T12:00:00+00:00",
        finished_at=None,
        candidates=(Candidate(3, 1, 0.1 + 0.2), Candidate(4, 0, 1 / 3), Candidate(4, 2, -0.0)),
        candidate_chromosomes=chromosomes,
        generation_bests={0: rng.normal(size=genes), 2: rng.normal(size=genes)},
        generation0=rng.normal(size=(4, genes)),
    )


def _same(a: RunResult, b: RunResult) -> bool:
    for field in RunResult.__dataclass_fields__:
        x, y = getattr(a, field), getattr(b, field)
        if isinstance(x, dict):
            if list(x) != list(y) or any(not np.array_equal(x[k], y[k]) for k in x):
                return False
        elif isinstance(x, np.ndarray):
            if x.dtype != y.dtype or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def test_a_cached_run_loads_back_exactly_every_float_included(tmp_path: Path) -> None:
    run = plan.study_plan(TINY)[0]
    cache = RunCache(tmp_path)
    stored = _result(run)
    cache.save(stored, FETCH)
    assert (tmp_path / file_name(run.key)).is_file() and "/" not in file_name(run.key)
    loaded = cache.load([run], lambda _: FETCH)[run.key]
    assert _same(loaded, stored)


def test_a_cached_run_of_another_spec_or_fetch_plan_is_ignored_and_named(tmp_path: Path) -> None:
    run = plan.study_plan(TINY)[0]
    lines: list[str] = []
    cache = RunCache(tmp_path, lines.append)
    cache.save(_result(run), FETCH)
    edited = replace(run, spec=run.spec.model_copy(update={"name": run.spec.name + "-edited"}))
    assert edited.idempotency_key() != run.idempotency_key()
    assert cache.load([edited], lambda _: FETCH) == {}
    assert len(lines) == 1 and str(cache.path(run)) in lines[0] and "ignoring" in lines[0]
    assert cache.load([run], lambda _: replace(FETCH, candidates=5)) == {}
    assert len(lines) == 2


def test_a_torn_cache_file_is_an_error_naming_the_file_and_the_fix(tmp_path: Path) -> None:
    run = plan.study_plan(TINY)[0]
    cache = RunCache(tmp_path)
    cache.save(_result(run), FETCH)
    path = cache.path(run)
    path.write_text(path.read_text()[:1000])
    with pytest.raises(StudyError, match="delete it") as raised:
        cache.load([run], lambda _: FETCH)
    assert str(path) in str(raised.value)


def _without_times(path: Path) -> dict[str, object]:
    stored = json.loads(path.read_text())
    return {k: v for k, v in stored.items() if k not in ("started_at", "finished_at")}


@pytest.mark.slow
def test_a_study_interrupted_and_finished_on_a_fresh_server_writes_the_same_report(
    tiny_study: TinyStudy, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(plan.BUDGETS, "reduced", TINY)
    assert plan.budget_for("reduced", 2) == TINY
    whole, resumed = tiny_study.out, tmp_path / "resumed"  # whole: run with --keep-runs
    args = [*ARGS, "--keep-runs"]
    files = sorted((whole / RUNS).glob("*.json"))
    names = {p.name for p in files}
    assert {file_name(key) for key in json.loads((whole / DATA).read_text())["runs"]} < names
    assert any(n.startswith("tuning__") for n in names)
    assert any(n.startswith("seeded__") for n in names)
    # the first machine finished every other run, then its disk went: a fresh data dir
    (resumed / RUNS).mkdir(parents=True)
    kept = files[::2]
    for path in kept:
        shutil.copy(path, resumed / RUNS / path.name)
    assert 0 < len(kept) < len(files)
    assert main([*args, "--data-dir", str(tmp_path / "data"), "--out", str(resumed)]) == 0
    for name in (REPORT, DATA):
        assert (resumed / name).read_bytes() == (whole / name).read_bytes()
    for path in files:  # the runs done again were written back, the same but for their times
        assert _without_times(resumed / RUNS / path.name) == _without_times(path)


def test_cached_runs_of_fetch_plans_without_best_so_far_still_match() -> None:
    from server.study.run_cache import fetch_json

    assert "best_so_far" not in fetch_json(FetchPlan(candidates=3))
    assert fetch_json(FetchPlan(sample_every=5, best_so_far=True))["best_so_far"] is True
