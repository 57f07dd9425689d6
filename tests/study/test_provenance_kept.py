"""Regenerating a report from its kept runs never overwrites provenance.json's record of the
original computation (its wall_s and the rest): the regeneration adds its own entry."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from core.study import plan
from server.cli.main import main
from server.study.provenance import PROVENANCE
from server.study.run_cache import RUNS
from tests.study.tiny_study import ARGS, TINY, TinyStudy


@pytest.mark.slow
def test_a_regeneration_from_kept_runs_keeps_the_original_record_and_adds_its_own(
    tiny_study: TinyStudy,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(plan.BUDGETS, "reduced", TINY)
    original = json.loads((tiny_study.out / PROVENANCE).read_text())
    assert original["evolved_runs"] > 0  # the fixture's study evolved its runs
    assert "regenerations" not in original
    # A clone: the committed report, its kept runs and its record (a computation of hours).
    clone = tmp_path / "clone"
    shutil.copytree(tiny_study.out / RUNS, clone / RUNS)
    record = original | {"wall_s": 2858.0}
    (clone / PROVENANCE).write_text(json.dumps(record, indent=1) + "\n")
    capsys.readouterr()

    for attempt in range(2):  # a fresh server each time, nothing evolved: every run loaded
        args = [*ARGS, "--keep-runs", "--data-dir", str(tmp_path / f"data{attempt}")]
        assert main([*args, "--out", str(clone)]) == 0

    said = capsys.readouterr().err
    assert "nothing was evolved, so the original computation's record is kept" in said
    assert "(wall_s 2858.0," in said and "regenerations[1]" in said
    kept = json.loads((clone / PROVENANCE).read_text())
    regenerations = kept.pop("regenerations")
    assert kept == record  # every field of the original as it was
    assert len(regenerations) == 2
    for entry in regenerations:
        assert entry["evolved_runs"] == 0
        assert entry["command"] == "umevo study paper --budget reduced --edition 2"
        assert entry["wall_s"] != 2858.0 and entry["finished_at"] >= original["finished_at"]
        assert set(entry) == set(original)  # a whole record of its own
