"""data.json's "statistics" section: every test with its statistic, p, Holm p, n and effect,
a function of data.json's per-seed values."""

from __future__ import annotations

import json

import pytest

from server.study.significance import study_statistics
from tests.study.synthetic import committed_data, synthetic_data

KEYS = {"test", "statistic", "p", "p_holm", "n_a", "n_b", "effect", "effect_name", "outcome"}


def test_every_family_of_the_committed_study_is_tested_and_corrected() -> None:
    stats = study_statistics(committed_data())
    families = stats["families"]
    assert set(families) == {"basic", "measures", "generality", "factorial", "scaling"}
    assert len(families["generality"]) == 16 and len(families["factorial"]) == 4
    for records in families.values():
        for r in records:
            assert set(r) >= KEYS
            assert 0.0 <= r["p"] <= r["p_holm"] <= 1.0
            assert -1.0 <= r["effect"] <= 1.0
    json.dumps(stats)  # JSON-able as it stands


def test_statistics_are_deterministic_functions_of_the_data() -> None:
    data = committed_data()
    assert study_statistics(data) == study_statistics(json.loads(json.dumps(data)))


def test_intervals_are_of_each_configurations_per_seed_values() -> None:
    data = synthetic_data([4.0, 6.0, 5.0, 5.0], hand_i=1.0)
    interval = study_statistics(data)["intervals"]["basic/I"]["measure_i"]
    assert interval["estimate"] == pytest.approx(5.0)
    assert 4.0 <= interval["low"] <= 5.0 <= interval["high"] <= 6.0


def test_a_family_without_its_runs_is_left_out() -> None:
    data = committed_data()
    data["generality"] = data["generality"][:3]
    data["scaling"] = [r for r in data["scaling"] if r["behaviours"] != 4 or r["degree"] != 2]
    families = study_statistics(data)["families"]
    assert len(families["generality"]) == 3
    assert "factorial" not in families and "scaling" not in families


def test_selection_is_tested_against_the_stored_best_run_by_run() -> None:
    data = synthetic_data([5.0 + 0.1 * k for k in range(10)], hand_i=1.0)
    for k, key in enumerate(data["configs"]["basic/I"]["runs"]):
        stored = dict(data["runs"][key]["validation"])
        stored["measure_i"] -= 0.5 + 0.01 * k  # every reported organiser validates higher
        data["runs"][key]["stored_best_validation"] = stored
    (record,) = study_statistics(data)["families"]["selection"]
    assert record["config"] == "basic/I" and record["against"] == "stored best"
    assert record["p"] == pytest.approx(2 / 2**10) and record["effect"] == 1.0
    assert record["outcome"] == "higher"


def test_no_selection_family_without_stored_best_validations() -> None:
    assert "selection" not in study_statistics(committed_data())["families"]
