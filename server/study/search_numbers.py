"""The second edition's numbers about the search: the selection of each reported organiser,
the tuning table, whether the GA reaches the hand-coded organiser, and the seeded runs.

Each is computed from runs read back from the server (`server.study.runner.RunResult`) with
`core.study`: chromosomes re-evaluated on the environments of their stream (selection or
tuning, never validation, except where a number says it is a validation).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from core.study import analysis
from core.study.baselines import HandCodedRule, hand_coded_chromosome
from core.study.budgets import Budget
from core.study.environments import selection_seeds, tuning_seeds
from core.study.selection import Selection, measure_scores, select
from core.study.tuning import SearchSetting, TuningRow, chosen
from server.study.runner import RunResult

REACH_ENVIRONMENTS = (
    "selection: each sampled generation's fittest chromosome (by its training fitness) and "
    "the hand-coded organiser, both scored on the same selection environments (never "
    "validation ones) with the run's fitness measure"
)


def reported(
    budget: Budget, result: RunResult, seeds: Sequence[int]
) -> tuple[np.ndarray, Selection | None]:
    """The chromosome a run reports, and the selection that chose it (None: the stored best,
    as the first edition reported)."""
    chromosomes = result.candidate_chromosomes
    if budget.selection_candidates <= 1 or chromosomes is None or len(result.candidates) < 2:
        return result.best_chromosome, None
    selection = select(result.run.spec, chromosomes, result.candidates, seeds)
    return chromosomes[selection.chosen], selection


def hand_coded_score(
    spec: ExperimentSpec,
    rule: HandCodedRule,
    seeds: Sequence[int],
    genes: np.ndarray | None = None,
) -> float:
    """The hand-coded organiser's score on `seeds`: `rule`'s, or the chromosome `genes`."""
    if genes is None:
        genes = hand_coded_chromosome(genome_layout(spec.organiser), rule)
    return float(measure_scores(spec, genes[None], seeds)[0])


def reach(result: RunResult, hand_score: float, seeds: Sequence[int]) -> dict[str, Any] | None:
    """The run's per-generation best scored on selection environments against the
    hand-coded organiser's score there: the first sampled generation that reaches it."""
    if not result.generation_bests:
        return None
    generations = sorted(result.generation_bests)
    genes = np.stack([result.generation_bests[g] for g in generations])
    scores = measure_scores(result.run.spec, genes, seeds)
    hits = [g for g, s in zip(generations, scores, strict=True) if s >= hand_score]
    return {
        "generations": generations,
        "scores": [float(s) for s in scores],
        "hand_coded_score": hand_score,
        "first_generation_reaching_hand_coded": hits[0] if hits else None,
        "best_score": float(scores.max()),
    }


def reach_summary(budget: Budget, per_run: Mapping[str, dict[str, Any] | None]) -> dict[str, Any]:
    """How often, and in how many generations, runs from random reach the hand-coded score."""
    rows = {k: v for k, v in per_run.items() if v is not None}
    firsts = [v["first_generation_reaching_hand_coded"] for v in rows.values()]
    reached = [f for f in firsts if f is not None]
    return {
        "environments": REACH_ENVIRONMENTS,
        "episodes": budget.selection_episodes,
        "every": budget.reach_every,
        "runs": rows,
        "reached": len(reached),
        "of": len(rows),
        "generations_to_reach": reached,
        "median_generations_to_reach": float(np.median(reached)) if reached else None,
    }


def seeded_numbers(
    budget: Budget,
    results: Mapping[str, RunResult],
    hand: np.ndarray,
    validation: Mapping[str, Any],
    reach_rows: Mapping[str, dict[str, Any] | None],
    hand_validation: Mapping[str, Any],
    supported: bool,
) -> dict[str, Any]:
    """Does a population seeded with the hand-coded organiser keep it and improve on it?"""
    if not supported:
        return {
            "ran": False,
            "reason": "this GA has no ga.initial_chromosomes spec field, so no population can "
            "be seeded; the seeded runs are skipped",
        }
    if not results:
        return {"ran": False, "reason": "this budget runs no seeded runs (seeded_seeds is empty)"}
    runs: dict[str, Any] = {}
    for key, r in sorted(results.items()):
        zero = r.generation0
        runs[key] = {
            "experiment_id": r.experiment_id,
            "seed": r.run.seed,
            "hand_coded_in_generation_0": bool(
                zero is not None and any(np.array_equal(row, hand) for row in zero)
            ),
            "validation": validation[key],
            "reach": reach_rows.get(key),
            "beats_hand_coded_on_validation": validation[key]["measure_i"]
            > hand_validation["measure_i"],
        }
    values = [v["validation"]["measure_i"] for v in runs.values()]
    return {
        "ran": True,
        "spec_field": "ga.initial_chromosomes",
        "encoding": "the seeded runs take the basic runs' search options; the hand-coded "
        "chromosome is encoded for their organiser encodings (core.um.encoding.encode_natural)",
        "runs": runs,
        "validation_i": dict(zip(("mean", "sd"), analysis.mean_sd(values), strict=True))
        if values
        else None,
        "hand_coded_validation_i": hand_validation["measure_i"],
    }


def tuning_table(
    budget: Budget,
    results: Mapping[str, RunResult],
    settings: Sequence[SearchSetting],
    skipped: list[dict[str, Any]],
) -> tuple[dict[str, Any], SearchSetting]:
    """The tuning study's table and its chosen setting (tuning environments only)."""
    assert budget.tuning is not None
    t = budget.tuning
    pick = tuning_seeds(t.selection_episodes)
    score = tuning_seeds(t.score_episodes, offset=t.selection_episodes)
    rows = []
    for setting in settings:
        members = sorted(
            (r for r in results.values() if r.run.config == f"tuning/{setting.name}"),
            key=lambda r: r.run.seed,
        )
        scores = []
        for r in members:
            genes, _ = reported(budget, r, pick)
            scores.append(float(measure_scores(r.run.spec, genes[None], score)[0]))
        rows.append(TuningRow(setting, tuple(r.run.seed for r in members), tuple(scores)))
    best = chosen(rows)
    return {
        "environments": "tuning",
        "selection_episodes": t.selection_episodes,
        "score_episodes": t.score_episodes,
        "population": t.population,
        "generations": t.generations,
        "grid": t.grid,
        "measure": "I",
        "score": "the run's organiser, picked among its candidates on the selection tuning "
        "episodes, scored on the other tuning episodes (measure I, mean over episodes)",
        "table": [r.describe() for r in rows],
        "skipped": skipped,
        "chosen": best.setting.name,
        "chosen_overrides": dict(best.setting.overrides),
    }, best.setting


def winners_curse(runs: Mapping[str, Any]) -> dict[str, Any]:
    """Over the runs with a selection: how the reported organiser's validation compares with
    the stored best's, and each one's validation over the fitness it was chosen by (the
    stored best's training fitness: the first edition's winner's curse)."""
    rows = [r for r in runs.values() if r.get("selection")]
    if not rows:
        return {}
    key = {"I": "measure_i", "II": "measure_ii"}

    def measure(r: Mapping[str, Any]) -> str:
        return key["II" if r["selection"].get("measure") == "min" else "I"]

    stored, chosen, ratio_stored, ratio_chosen = [], [], [], []
    for r in rows:
        m = measure(r)
        s = r["selection"]
        stored.append(r["stored_best_validation"][m])
        chosen.append(r["validation"][m])
        if r["best_fitness"] > 0:
            ratio_stored.append(r["stored_best_validation"][m] / r["best_fitness"])
        score = s["candidates"][s["chosen"]]["selection_score"]
        if score > 0:
            ratio_chosen.append(r["validation"][m] / score)
    return {
        "runs_selected": len(rows),
        "runs_reporting_another_than_the_stored_best": sum(
            not r["selection"]["chosen_is_stored_best"] for r in rows
        ),
        "mean_validation_gain_over_stored_best": float(np.mean(chosen) - np.mean(stored)),
        "median_validation_over_training_of_stored_best": float(np.median(ratio_stored))
        if ratio_stored
        else None,
        "median_validation_over_selection_score_of_reported": float(np.median(ratio_chosen))
        if ratio_chosen
        else None,
    }


def selection_seeds_for(budget: Budget) -> list[int]:
    return selection_seeds(budget.selection_episodes)
