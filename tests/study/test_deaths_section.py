"""data.json's `deaths` (server/study/deaths.py): made from traced broader-validation episodes,
plain JSON, and the report's sentences about deaths carry its numbers and tests."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from core.study.budgets import budget_for
from core.study.environments import broad_validation_seeds
from core.study.validation import broad_validation_spec, validate
from server.study.deaths import deaths_numbers, deaths_text
from server.study.figures import survival_figure
from server.study.report import render_markdown
from tests.study.synthetic import synthetic_data

SPEC = ExperimentSpec(evaluation={"copies": 2, "steps": 250, "battery_life_s": 3.0})
EPISODES = 3


@pytest.fixture(scope="module")
def section() -> dict[str, object]:
    layout = genome_layout(SPEC.organiser)
    rng = np.random.default_rng(5)
    organisers = {f"basic/I/seed-{k}": rng.uniform(-1, 1, size=layout.n_genes) for k in (1, 2, 3)}
    return deaths_numbers(SPEC, organisers, hand_coded_chromosome(layout), EPISODES)


def test_the_deaths_section_is_plain_json_for_both_arenas(section: dict) -> None:
    json.dumps(section, allow_nan=False)
    assert section["episodes"] == EPISODES and set(section["arenas"]) == {"default", "held_out"}
    for arena in section["arenas"].values():
        evolved, hand = arena["groups"]["evolved"], arena["groups"]["hand-coded"]
        assert evolved["robots"] == 3 * EPISODES * 2 and hand["robots"] == EPISODES * 2
        assert sum(evolved["cause"].values()) == evolved["deaths"]
        assert {r["what"] for r in arena["comparison"]} >= {"survival", "cause at death"}
        assert set(arena["organisers"]) == {*(f"basic/I/seed-{k}" for k in (1, 2, 3)), "hand-coded"}


def test_the_section_scores_are_the_broad_validation_of_each_organiser(section: dict) -> None:
    layout = genome_layout(SPEC.organiser)
    hand = validate(
        broad_validation_spec(SPEC), hand_coded_chromosome(layout), broad_validation_seeds(EPISODES)
    )
    default = section["arenas"]["default"]
    assert default["measure_i"]["hand-coded"] == float(hand.measure_i[0])
    ends = default["organisers"]["hand-coded"]
    assert ends["survival"] == float(hand.survival[0])
    assert len(ends["end_s"]) == EPISODES * 2


def test_the_held_out_arena_meets_other_obstacles_than_the_default(section: dict) -> None:
    a, b = section["arenas"]["default"], section["arenas"]["held_out"]
    assert (a["organisers"], a["measure_i"]) != (b["organisers"], b["measure_i"])


def test_the_deaths_paragraph_is_made_from_the_sections_numbers(section: dict) -> None:
    data = {"deaths": section}
    text = deaths_text(data)
    default = section["arenas"]["default"]
    assert text.startswith("**Deaths.** In the default arena, on 3 broader-validation episodes")
    at_end = default["groups"]["hand-coded"]["survival"]["at_end"]
    assert f"{100 * at_end:.0f} % of the hand-coded organiser's survive" in text
    assert "In the held-out arena" in text and "do not see" not in text
    survival = next(r for r in default["comparison"] if r["what"] == "survival")
    if survival["p"] is not None:
        assert "log-rank" in text


def test_the_report_writes_the_deaths_paragraph_in_its_results_only_with_the_section(
    section: dict,
) -> None:
    data = synthetic_data([10.0 + 0.1 * k for k in range(10)], hand_i=10.0)
    assert deaths_text(data) == ""
    text = render_markdown(data)
    assert "**Deaths.**" not in text and "do not see the robot" not in text
    results = render_markdown(data | {"deaths": section}).split("## Results")[1]
    assert deaths_text({"deaths": section}) in results.split("## Conclusion")[0]


def test_only_the_third_edition_asks_for_deaths_on_fifty_broad_validation_episodes() -> None:
    for edition in (1, 2):
        budget = budget_for("full", edition)
        assert budget.deaths_episodes == 0 and "deaths_episodes" not in budget.describe()
    assert budget_for("full", 3).describe()["deaths_episodes"] == 50
    assert budget_for("reduced", 3).deaths_episodes > 0


def test_survival_by_cause_is_tested_per_cause_and_drawn_from_the_section(section: dict) -> None:
    default = section["arenas"]["default"]
    assert section["horizon_s"] == SPEC.evaluation.steps * SPEC.evaluation.dt_s
    assert [r["cause"] for r in default["by_cause"]] == ["wall", "stationary", "moving", "battery"]
    survival = next(r for r in default["comparison"] if r["what"] == "survival")
    if survival["p"] is not None:
        interval = survival["effect_interval"]
        assert interval["low"] <= survival["effect"] <= interval["high"]
    text = deaths_text({"deaths": section})
    assert "By cause ([the figure below](figures/survival-by-cause.png)" in text
    assert "![survival by cause](figures/survival-by-cause.png)" in text
    png = survival_figure(section)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
