"""The tuning study: the GA's unpublished choices, chosen by experiment on tuning environments.

The paper fixes tournament selection, crossover, mutation, single elitism and Table I; the
mutation operator, its step and rate, the initial ranges, the encoding of the abstract
variables' rates and a scaling of the utility variables are ours. Each `SearchSetting` is a set
of spec overrides (dotted field names). Every setting runs the same short GA runs (same spec
seeds, from a block of their own, so the same training environments), each run's organiser is
picked on some tuning environments and scored on the other tuning environments; the setting
with the best mean score is the second edition's. Neither training seeds of the study nor
validation ever meet a tuning environment (core.study.environments).

A setting whose fields this version of the spec lacks is skipped, and named as skipped.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from pydantic import BaseModel

from core.spec import ExperimentSpec
from core.study import statistics as st
from core.study.budgets import Budget
from core.study.environments import STUDY_SEED, tuning_run_seed
from core.study.plan import QUARTET, StudyRun, make_spec


@dataclass(frozen=True)
class SearchSetting:
    name: str
    overrides: Mapping[str, Any]  # dotted spec fields, e.g. {"ga.mutation": "gaussian"}


FIRST_EDITION = SearchSetting("first-edition", {})
_GAUSSIAN = {"ga.mutation": "gaussian", "ga.mutation_rate": 0.02}
_SCALED = {"organiser.variable_scaling": "normalised"}
_LOG_RATES = {"organiser.rate_encoding": "log"}

#: The reduced budget's grid: one change at a time, and all of them together.
SMALL_GRID: tuple[SearchSetting, ...] = (
    FIRST_EDITION,
    SearchSetting("rate-0.02", {"ga.mutation_rate": 0.02}),
    SearchSetting("init-3", {"ga.init_range": 3.0}),
    SearchSetting("gaussian-0.3", _GAUSSIAN | {"ga.mutation_sigma": 0.3}),
    SearchSetting("normalised", _SCALED),
    SearchSetting("log-rates", _LOG_RATES),
    SearchSetting("abstract-3", {"ga.abstract_init_range": 3.0}),
    SearchSetting("all", _GAUSSIAN | {"ga.mutation_sigma": 0.3} | _SCALED | _LOG_RATES),
)


def _large_grid() -> tuple[SearchSetting, ...]:
    """The full budget's grid: mutation x variable scaling x rate encoding, factorial, then
    the initial ranges and the mutation rate one at a time."""
    mutations = {
        "creep": {},
        "gauss-0.1": _GAUSSIAN | {"ga.mutation_sigma": 0.1},
        "gauss-0.5": _GAUSSIAN | {"ga.mutation_sigma": 0.5},
    }
    scalings = {"raw": {}, "normalised": _SCALED}
    encodings = {"linear": {}, "log": _LOG_RATES}
    settings = []
    for (m, mo), (s, so), (e, eo) in itertools.product(
        mutations.items(), scalings.items(), encodings.items()
    ):
        name = "first-edition" if not (mo or so or eo) else f"{m}/{s}/{e}"
        settings.append(SearchSetting(name, mo | so | eo))
    # The remaining options one at a time, on normalised variables (the reduced grid's best).
    settings += [
        SearchSetting("normalised+abstract-3", _SCALED | {"ga.abstract_init_range": 3.0}),
        SearchSetting("normalised+init-3", _SCALED | {"ga.init_range": 3.0}),
        SearchSetting("normalised+rate-0.02", _SCALED | {"ga.mutation_rate": 0.02}),
    ]
    return tuple(settings)


LARGE_GRID = _large_grid()
GRIDS = {"small": SMALL_GRID, "large": LARGE_GRID}


def missing_fields(overrides: Mapping[str, Any]) -> list[str]:
    """The dotted fields of `overrides` that ExperimentSpec does not have."""
    missing = []
    for dotted in overrides:
        model: type[BaseModel] = ExperimentSpec
        for part in dotted.split("."):
            info = model.model_fields.get(part)
            if info is None:
                missing.append(dotted)
                break
            annotation = info.annotation
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                model = annotation
    return missing


def available(grid: Sequence[SearchSetting]) -> tuple[list[SearchSetting], list[dict[str, Any]]]:
    """The settings this spec can express, and the skipped ones with the fields they lack."""
    kept, skipped = [], []
    for setting in grid:
        missing = missing_fields(setting.overrides)
        if missing:
            skipped.append({"setting": setting.name, "missing_fields": missing})
        else:
            kept.append(setting)
    return kept, skipped


def tuning_plan(budget: Budget, settings: Sequence[SearchSetting]) -> list[StudyRun]:
    """Short GA runs of the basic quartet (measure I), `budget.tuning.seeds` per setting."""
    if budget.tuning is None:
        return []
    t = budget.tuning
    short = replace(budget, population=t.population)
    runs = []
    for setting in settings:
        for k in range(t.seeds):
            seed = tuning_run_seed(k)
            key = f"tuning/{setting.name}/seed-{seed}"
            spec = make_spec(
                short, f"study-{budget.name}/{key}", QUARTET, t.generations, seed,
                overrides=setting.overrides,
            )  # fmt: skip
            runs.append(StudyRun(key, "tuning", "I", QUARTET, 2, seed, spec))
    return runs


def interval(values: Sequence[float]) -> tuple[float, float]:
    """The mean's percentile-bootstrap 95 % interval (both ends the value for one run)."""
    mean = st.interval(values, st.rng_for(STUDY_SEED, "tuning table"))
    if math.isnan(mean.low):
        return mean.estimate, mean.estimate
    return mean.low, mean.high


@dataclass(frozen=True)
class TuningRow:
    setting: SearchSetting
    seeds: tuple[int, ...]
    scores: tuple[float, ...]  # per run: the selected organiser's mean tuning-episode measure I

    def describe(self) -> dict[str, Any]:
        low, high = interval(self.scores)
        return {
            "setting": self.setting.name,
            "overrides": dict(self.setting.overrides),
            "seeds": list(self.seeds),
            "scores": list(self.scores),
            "mean": float(np.mean(self.scores)),
            "interval": [low, high],
        }


def chosen(rows: Sequence[TuningRow]) -> TuningRow:
    """The setting with the highest mean score; the earlier one (first edition first) on a tie."""
    means = [float(np.mean(r.scores)) for r in rows]
    return rows[int(np.argmax(means))]
