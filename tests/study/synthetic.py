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

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "results" / "reduced" / "data.json"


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
