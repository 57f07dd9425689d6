"""Synthetic data.json for report tests: the committed reduced study's structure, with the
per-seed validation values of the basic measure-I runs (and optionally the generality runs)
replaced by values whose comparison with the hand-coded organiser is known."""

from __future__ import annotations

import copy
import json
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

# The first edition's reduced study: a committed data.json without the second edition's parts.
COMMITTED = (
    Path(__file__).resolve().parents[2] / "docs" / "results" / "edition-1" / "reduced" / "data.json"
)


@cache
def _committed() -> str:
    return COMMITTED.read_text()


def committed_data() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(_committed())
    data.pop("statistics", None)
    return data


def _set_seeds(data: dict[str, Any], config: str, values: Sequence[float]) -> None:
    c = data["configs"][config]
    template = data["runs"][c["runs"][0]]
    for key in c["runs"]:
        del data["runs"][key]
    keys = []
    for seed, value in enumerate(values, start=1):
        key = f"{config}/seed-{seed}"
        run = copy.deepcopy(template)
        run["seed"] = seed
        run["validation"]["measure_i"] = float(value)
        data["runs"][key] = run
        keys.append(key)
    c["runs"], c["seeds"] = keys, list(range(1, len(values) + 1))


def synthetic_data(
    evolved_i: Sequence[float],
    hand_i: float,
    generality_i: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Basic measure-I seeds validated at `evolved_i`, its hand-coded organiser at `hand_i`;
    every generality combination's seeds at `generality_i` against a hand-coded `hand_i`."""
    data = committed_data()
    _set_seeds(data, "basic/I", evolved_i)
    data["configs"]["basic/I"]["hand_coded"]["measure_i"] = float(hand_i)
    data["budget"]["basic_seeds"] = list(range(1, len(evolved_i) + 1))
    if generality_i is not None:
        for config in data["generality"]:
            if config != "basic/I":
                _set_seeds(data, config, generality_i)
                data["configs"][config]["hand_coded"]["measure_i"] = float(hand_i)
        data["budget"]["generality_seeds"] = list(range(1, len(generality_i) + 1))
    return data


def with_second_edition(
    data: dict[str, Any], tuning_scores: dict[str, Sequence[float]], seeded_i: Sequence[float]
) -> dict[str, Any]:
    """Add the second edition's sections in the shape server.study.numbers writes them: a
    tuning table (first row the first edition), the re-tuned rule, selection, reach, and seeded
    runs validated at `seeded_i` against the basic hand-coded organiser."""
    rows = [
        {"setting": name, "overrides": {} if k == 0 else {"ga.mutation_rate": 0.01 * k},
         "seeds": list(range(1, len(s) + 1)), "scores": [float(v) for v in s],
         "mean": sum(s) / len(s), "interval": [min(s), max(s)]}
        for k, (name, s) in enumerate(tuning_scores.items())
    ]  # fmt: skip
    best = max(rows, key=lambda r: r["mean"])
    data["tuning"] = {"environments": "tuning", "score": "mean measure I", "table": rows,
                      "skipped": [], "chosen": best["setting"],
                      "chosen_overrides": best["overrides"]}  # fmt: skip
    data["hand_coded_tuning"] = {
        "episodes": 4, "measure": "I", "table": [{"score": 1.0}, {"score": 2.0}],
        "untuned": {"battery_low": 0.3, "score": 1.0}, "tuned": {"battery_low": 0.4, "score": 2.0},
    }  # fmt: skip
    data["selection"] = {"k": 5, "from_last_generations": 10, "episodes": 4,
                         "environments": "selection", "rule": "the highest score wins"}  # fmt: skip
    data["reach"] = {"environments": "selection", "episodes": 4, "every": 5, "runs": {},
                     "reached": 1, "of": 2, "generations_to_reach": [15],
                     "median_generations_to_reach": 15.0}  # fmt: skip
    template = data["runs"][data["configs"]["basic/I"]["runs"][0]]
    runs = {}
    for seed, value in enumerate(seeded_i, start=1):
        validation = copy.deepcopy(template["validation"]) | {"measure_i": float(value)}
        runs[f"seeded/I/seed-{seed}"] = {"seed": seed, "hand_coded_in_generation_0": True,
                                         "validation": validation}  # fmt: skip
    data["seeded"] = {
        "ran": True, "spec_field": "ga.initial_chromosomes", "encoding": "raw variables",
        "runs": runs, "hand_coded_validation_i": data["configs"]["basic/I"]["hand_coded"][
            "measure_i"],
    }  # fmt: skip
    return data
