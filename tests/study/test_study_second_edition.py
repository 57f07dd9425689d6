"""`umevo study paper` (second edition) with a tiny budget: every part of the study runs and
lands in data.json (the tuning table, the selection of each reported organiser, the re-tuned
baseline, the reach of the hand-coded organiser, the seeded runs and the cost)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from core.study import plan
from server.cli.main import main
from server.study.report import DATA
from tests.study.tiny_study import ARGS, TINY, TinyStudy

pytestmark = pytest.mark.slow


def test_second_edition_study_records_every_part_of_the_search(
    tiny_study: TinyStudy, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tiny_study.out
    data = json.loads((out / DATA).read_text())
    assert data["edition"] == 2 and set(data["streams"]) == {
        "training", "tuning", "selection", "validation",
    }  # fmt: skip

    tuning = data["tuning"]
    assert tuning["environments"] == "tuning" and tuning["table"][0]["setting"] == "first-edition"
    means = {row["setting"]: row["mean"] for row in tuning["table"]}
    assert means[tuning["chosen"]] == max(means.values())
    assert all(len(row["scores"]) == 2 for row in tuning["table"])
    basic = next(run for key, run in data["runs"].items() if key.startswith("basic/"))
    assert basic["selection"]["k"] <= 3 and basic["selection"]["episodes"] == 2
    scores = [c["selection_score"] for c in basic["selection"]["candidates"]]
    assert scores[basic["selection"]["chosen"]] == max(scores)
    assert basic["selection"]["candidates"][0]["generation"] == basic["best_generation"]

    hand = data["hand_coded_tuning"]
    assert hand["tuned"]["score"] >= hand["untuned"]["score"]
    assert {k: v for k, v in hand["tuned"].items() if k != "score"} == data["hand_coded_rule"]

    reach = data["reach"]
    assert reach["of"] == 2 and reach["environments"].startswith("selection")
    for row in reach["runs"].values():
        assert row["generations"] == [0, 2, 4]
    seeded = data["seeded"]
    if seeded["ran"]:
        assert all(r["hand_coded_in_generation_0"] for r in seeded["runs"].values())
    else:
        assert "ga.initial_chromosomes" in seeded["reason"]
    cost = data["cost"]
    assert cost["total_robot_steps"] == sum(cost["robot_steps"].values()) > 0
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["robot_steps"] == cost["total_robot_steps"]

    # the same study again, on the same database, reuses every run and every number
    monkeypatch.setitem(plan.BUDGETS, "reduced", TINY)
    again = tmp_path / "again"
    assert main([*ARGS, "--data-dir", str(tiny_study.data_dir), "--out", str(again)]) == 0
    assert json.loads((again / DATA).read_text()) == data
