"""`umevo study paper --budget reduced --check`: the committed report of the third edition, the
default (docs/results/reduced), regenerates from one command, byte for byte."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli.main import main
from server.study.figures import FIGURE_NAMES, THIRD_FIGURE_NAMES
from server.study.report import DATA

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "results" / "reduced"

pytestmark = pytest.mark.slow


def test_third_edition_reduced_report_regenerates_with_every_key_of_issue_23(
    tmp_path: Path,
) -> None:
    args = ["study", "paper", "--budget", "reduced", "--check"]  # no --edition: the default
    code = main([*args, "--data-dir", str(tmp_path / "data"), "--out", str(COMMITTED)])
    assert code == 0, (
        "the reduced third edition no longer regenerates docs/results/reduced; if the change "
        "is intended, run 'umevo study paper --budget reduced' and commit it"
    )
    data = json.loads((COMMITTED / DATA).read_text())
    assert data["edition"] == 3
    for key in ("baselines", "search_comparison", "headline", "generality_tests", "oracle"):
        assert data[key], key
    assert data["deaths"]["episodes"] == 12 and data["pending_steps"] == []
    assert data["validation"]["stream"] == "broad_validation"
    assert data["oracle"]["episodes"] == 4  # reduced; full has 50
    assert len(data["budget"]["generality_seeds"]) == 3  # reduced; full has 10
    assert data["budget"]["validation_episodes"] == 12  # reduced; full has 50
    for figure in (*FIGURE_NAMES, *THIRD_FIGURE_NAMES):
        assert (COMMITTED / "figures" / figure).stat().st_size > 10_000
