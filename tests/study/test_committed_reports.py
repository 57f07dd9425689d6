"""Every committed report that today's report code writes is exactly what that code renders from
the data.json beside it, so no number or sentence in a report can drift from its data.

The first edition's full report is the exception, kept as its 2026 report code wrote it
(README.md says so); the reduced study's regeneration from the service is tested, slowly, in
test_paper_study.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.study.figures import FIGURE_NAMES, THIRD_FIGURE_NAMES
from server.study.report import DATA, REPORT, render_markdown

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
RENDERED_BY_TODAYS_CODE = [
    "full",
    "reduced",
    "edition-1/reduced",
    "edition-3/reduced",
    "edition-3/full",
]


@pytest.mark.parametrize("report", RENDERED_BY_TODAYS_CODE)
def test_committed_report_is_its_data_rendered(report: str) -> None:
    folder = RESULTS / report
    data = json.loads((folder / DATA).read_text())
    assert (folder / REPORT).read_text() == render_markdown(data), (
        f"docs/results/{report}/{REPORT} is not what the report code renders from its {DATA}; "
        f"regenerate it (umevo study paper --budget ... --out docs/results/{report})"
    )


@pytest.mark.parametrize("report", ["full", "reduced"])
def test_second_edition_report_carries_every_figure(report: str) -> None:
    for figure in FIGURE_NAMES:
        path = RESULTS / report / "figures" / figure
        assert path.stat().st_size > 10_000, f"{path} is missing or nearly empty"


def test_the_full_third_edition_holds_every_key_and_size_issue_23_asks_for() -> None:
    folder = RESULTS / "edition-3" / "full"
    data = json.loads((folder / DATA).read_text())
    assert data["edition"] == 3 and data["pending_steps"] == []
    for key in ("oracle", "search_comparison", "baselines", "deaths", "headline"):
        assert data[key], f"data.json of the full third edition has no {key!r}"
    assert len(data["budget"]["generality_seeds"]) >= 10
    assert data["budget"]["validation_episodes"] >= 50
    assert data["oracle"]["episodes"] == 50 and data["deaths"]["episodes"] == 50
    for figure in (*FIGURE_NAMES, *THIRD_FIGURE_NAMES):
        path = folder / "figures" / figure
        assert path.stat().st_size > 10_000, f"{path} is missing or nearly empty"
