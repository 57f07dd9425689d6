"""Survival curves and the comparisons of deaths between organisers, on constructed lives."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.study.deaths import Death, Lives
from core.study.survival import (
    compare,
    kaplan_meier,
    lives_record,
    lives_summary,
    per_organiser_survival,
    pooled,
)

BEHAVIOURS = ("B1.1", "B2.1", "B3.1", "B4.1")
HORIZON = 6.0


def _lives(ends: list[tuple[float, str]], behaviour: str = "B1.1", sector: str = "front") -> Lives:
    """Lives from (time, cause) pairs, cause "survived" for a copy that reached the horizon."""
    deaths = []
    for k, (t, cause) in enumerate(ends):
        if cause == "survived":
            continue
        hit = cause != "battery"
        deaths.append(
            Death(
                episode=k,
                copy=0,
                step=int(t / 0.02),
                time_s=t,
                cause=cause,
                behaviour=behaviour,
                motion="forward" if behaviour == "B1.1" else "turning",
                bearing_deg=0.0 if hit else None,
                sector=sector if hit else None,
                warning_s=0.1 if hit else None,
                warned=True if hit else None,
            )
        )
    return Lives(
        time_s=np.array([t for t, _ in ends]),
        died=np.array([c != "survived" for _, c in ends]),
        cause=tuple(c for _, c in ends),
        copy_fitness=np.zeros((len(ends), 1)),
        termination=np.zeros((len(ends), 1), dtype=np.int8),
        deaths=tuple(deaths),
        horizon_s=HORIZON,
    )


def test_kaplan_meier_of_a_textbook_case() -> None:
    time = np.array([1.0, 2.0, 2.0, 3.0, 5.0, 6.0])
    event = np.array([True, True, False, True, False, False])
    km = kaplan_meier(time, event, HORIZON)
    # at risk 6, 5, 3 at t = 1, 2, 3: S = 5/6, 5/6 * 4/5, 2/3 * 2/3
    assert km["time_s"] == [1.0, 2.0, 3.0]
    assert km["survival"] == pytest.approx([5 / 6, 2 / 3, 4 / 9])
    assert km["at_end"] == pytest.approx(4 / 9)
    assert km["median_s"] == 3.0
    assert km["rmst_s"] == pytest.approx(1 + 5 / 6 + 2 / 3 + 3 * 4 / 9)


def test_kaplan_meier_without_deaths_stays_at_one_and_has_no_median() -> None:
    km = kaplan_meier(np.full(4, HORIZON), np.zeros(4, bool), HORIZON)
    assert (km["at_end"], km["median_s"], km["rmst_s"]) == (1.0, None, HORIZON)


def test_early_deaths_against_survivors_are_a_detectable_survival_difference() -> None:
    early = _lives([(0.5 + 0.1 * k, "moving") for k in range(20)])
    late = _lives([(HORIZON, "survived")] * 18 + [(5.0, "wall"), (5.5, "wall")])
    records = {r["what"]: r for r in compare(early, late, BEHAVIOURS, seed=1)}
    survival = records["survival"]
    assert survival["test"] == "log-rank" and survival["p"] < 1e-6
    assert survival["effect"] < -4.0  # restricted mean survival: about 1.5 s against 5.9 s
    assert survival["survival_at_end"] == [0.0, pytest.approx(0.9)]
    cause = records["cause at death"]
    assert cause["categories"] == ["wall", "moving"] and cause["effect"] == pytest.approx(1.0)
    assert all(r["p_holm"] >= r["p"] for r in records.values() if r["p"] is not None)


def test_identical_groups_show_no_difference() -> None:
    ends = [(1.0 + 0.2 * k, "moving" if k % 2 else "wall") for k in range(10)] + [
        (HORIZON, "survived")
    ] * 5
    a, b = _lives(ends), _lives(ends)
    records = {r["what"]: r for r in compare(a, b, BEHAVIOURS, seed=1)}
    assert records["survival"]["p"] == pytest.approx(1.0)
    assert records["cause at death"]["p"] == pytest.approx(1.0)
    assert not any(r.get("significant") for r in records.values())


def test_a_distribution_nobody_varies_is_reported_untestable_with_its_reason() -> None:
    a = _lives([(1.0, "moving")] * 5)
    b = _lives([(2.0, "moving")] * 5)
    records = {r["what"]: r for r in compare(a, b, BEHAVIOURS, seed=1)}
    assert records["cause at death"]["p"] is None
    assert "fewer than two categories" in records["cause at death"]["reason"]
    assert "p_holm" not in records["cause at death"]


def test_the_behaviour_killed_in_is_compared_between_groups() -> None:
    a = _lives([(1.0, "moving")] * 30, behaviour="B4.1", sector="front")
    b = _lives([(1.0, "moving")] * 30, behaviour="B1.1", sector="rear")
    records = {r["what"]: r for r in compare(a, b, BEHAVIOURS, seed=1)}
    assert records["behaviour at death"]["p"] < 0.001
    assert records["behaviour at death"]["categories"] == ["B1.1", "B4.1"]
    assert records["sector at death"]["p"] < 0.001
    assert records["motion at death"]["effect"] == pytest.approx(1.0)
    # every robot of both groups died at the same instant: log-rank has nothing to rank
    assert records["survival"]["p"] is None and "same time" in records["survival"]["reason"]


def test_summary_counts_what_killed_and_when_and_is_plain_json() -> None:
    lives = _lives([(1.0, "moving"), (2.0, "battery"), (HORIZON, "survived"), (3.0, "wall")])
    summary = lives_summary(lives, BEHAVIOURS)
    assert (summary["robots"], summary["deaths"], summary["collisions"]) == (4, 3, 2)
    assert summary["cause"] == {"wall": 1, "stationary": 0, "moving": 1, "battery": 1}
    assert summary["sector"]["front"] == 2 and summary["warned_share"] == 1.0
    assert summary["survival_by_cause"]["moving"]["at_end"] == pytest.approx(3 / 4)
    assert summary["behaviour_motion"] == [{"behaviour": "B1.1", "motion": "forward", "count": 2}]
    record = lives_record(lives)
    assert record["cause"][2] == "survived" and record["survival"] == 0.25
    json.dumps([summary, record], allow_nan=False)


def test_per_organiser_survival_tests_each_organisers_share_against_the_reference() -> None:
    organisers = [
        _lives([(1.0, "moving")] * k + [(HORIZON, "survived")] * (10 - k)) for k in range(1, 11)
    ]
    reference = _lives([(HORIZON, "survived")] * 10)
    out = per_organiser_survival(organisers, reference)
    assert out["reference"] == 1.0 and out["values"][0] == pytest.approx(0.9)
    assert out["test"] == "Wilcoxon signed-rank" and out["p"] < 0.01 and out["effect"] == -1.0
    assert pooled(organisers).time_s.size == 100
    same = per_organiser_survival([reference, reference], reference)
    assert same["p"] is None and same["reason"] == "no difference"
