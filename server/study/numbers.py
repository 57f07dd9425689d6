"""Every number of the study report, computed from the stored runs (and nothing else).

`study_numbers` turns the runs read back from the server into one JSON-able mapping (the
report's data.json) plus the traces its figures draw. Validation, baselines and the analysis
of the evolved organiser re-evaluate chromosomes with `core`: pure functions of the stored
chromosomes and the study's validation seed.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from core.evaluation.evaluate import Trace, evaluate, replay
from core.evaluation.organiser import genome_layout
from core.evolution import gene_ranges
from core.rng import generation_seed
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE
from core.spec import ExperimentSpec
from core.study import analysis
from core.study.baselines import (
    HandCodedRule,
    RuleTuning,
    hand_coded_chromosome,
    random_chromosomes,
)
from core.study.environments import STREAMS_NOTE, STUDY_SEED, THIRD_STREAMS_NOTE
from core.study.plan import (
    FAMILIES,
    QUARTET,
    Budget,
    combination_code,
    family_of,
    generality_combinations,
    scaling_configs,
)
from core.study.rule_family import FamilyRule, family_chromosome
from core.study.validation import (
    Validation,
    ValidationEnvironments,
    validate,
    validation_environments,
)
from core.um.encoding import scaled_variable_legend
from core.um.genome import render_abstract_variables
from server.study.deaths import deaths_numbers
from server.study.runner import RunResult
from server.study.search_numbers import (
    hand_coded_score,
    reach,
    reach_summary,
    reported,
    seeded_numbers,
    selection_seeds_for,
    winners_curse,
)

ANALYSIS_EPISODES = 4


@dataclass(frozen=True)
class StudyNumbers:
    data: dict[str, Any]  # JSON-able: data.json
    curves: dict[str, dict[str, analysis.Band]]  # config -> {"best"|"mean": band over seeds}
    traces: list[Trace]  # the analysed organiser on the first validation episodes
    analysed: RunResult
    analysed_chromosome: np.ndarray  # the analysed run's reported organiser
    # every run's reported organiser by run key (the third edition's analysis steps read it)
    reported: dict[str, np.ndarray] = field(default_factory=dict)


def _validation_summary(v: Validation, b: int) -> dict[str, Any]:
    share = v.mean_share[b]
    return {
        "measure_i": float(v.measure_i[b]),
        "measure_ii": float(v.measure_ii[b]),
        "survival": float(v.survival[b]),
        "collision": float(v.termination_share(COLLIDED_WALL_OR_OBSTACLE)[b]),
        "collision_moving": float(v.termination_share(COLLIDED_MOVING_OBSTACLE)[b]),
        "battery": float(v.termination_share(BATTERY_DEPLETED)[b]),
        "family_share": {
            f: float(sum(s for c, s in zip(v.behaviours, share, strict=True) if family_of(c) == f))
            for f in FAMILIES
        },
    }


def _stats(values: list[float]) -> dict[str, float]:
    mean, sd = analysis.mean_sd(values)
    return {"mean": mean, "sd": sd}


@dataclass(frozen=True)
class SearchInputs:
    """What the study computed before its main runs: the re-tuned rule, the tuning study,
    and the seeded runs (all absent in the first edition)."""

    rule_tuning: RuleTuning | None = None
    tuning: dict[str, Any] | None = None
    seeded: Mapping[str, RunResult] = field(default_factory=dict)
    seeding_supported: bool = False
    # Third edition: the hand-coded family's member re-tuned per combination code ("1212"),
    # each configuration's baseline (core.study.baseline_search); the quartet's for the rest.
    family_rules: Mapping[str, FamilyRule] = field(default_factory=dict)


QUARTET_CODE = combination_code(QUARTET)


def baseline_chromosome(
    spec: ExperimentSpec, rule: HandCodedRule, family_rules: Mapping[str, FamilyRule]
) -> np.ndarray:
    """A configuration's hand-coded organiser: its combination's re-tuned family member (third
    edition; the quartet's for the scaling runs), else the edition's `rule`."""
    layout = genome_layout(spec.organiser)
    if not family_rules:
        return hand_coded_chromosome(layout, rule)
    code = combination_code(tuple(spec.organiser.behaviours))
    return family_chromosome(layout, family_rules.get(code, family_rules[QUARTET_CODE]))


def episode_values(v: Validation, rows: slice) -> list[list[float]]:
    """Measure I per organiser and episode (the rows of `v` in `rows`): the paired analyses'
    input (core.study.paired), every organiser on the same episodes."""
    return np.asarray(v.copy_fitness.sum(axis=2)[rows], dtype=np.float64).tolist()


def study_numbers(
    budget: Budget, results: Mapping[str, RunResult], inputs: SearchInputs | None = None
) -> StudyNumbers:
    inputs = inputs or SearchInputs()
    environments = validation_environments(budget.edition, budget.validation_episodes)
    seeds = environments.seeds
    picking = selection_seeds_for(budget)
    rule = inputs.rule_tuning.rule if inputs.rule_tuning else HandCodedRule()
    second = budget.edition >= 2  # the second edition's sections, kept by the third
    third = budget.edition >= 3
    by_config: dict[str, list[RunResult]] = defaultdict(list)
    for result in [*results.values(), *inputs.seeded.values()]:
        by_config[result.run.config].append(result)

    runs: dict[str, Any] = {}
    configs: dict[str, Any] = {}
    curves: dict[str, dict[str, analysis.Band]] = {}
    reach_rows: dict[str, dict[str, Any] | None] = {}
    hand_selection: dict[str, float] = {}
    reported_genes: dict[str, np.ndarray] = {}
    for config, members in by_config.items():
        members.sort(key=lambda r: r.run.seed)
        spec = members[0].run.spec
        layout = genome_layout(spec.organiser)
        picked = [reported(budget, r, picking) for r in members]
        chosen = np.stack([c for c, _ in picked])
        reported_genes.update((r.run.key, c) for r, (c, _) in zip(members, picked, strict=True))
        stored = [r.best_chromosome[None] for r in members] if second else []
        validated = environments.spec(spec)
        validation = validate(validated, np.vstack([chosen, *stored]), seeds)
        hand_genes = np.stack(
            [baseline_chromosome(spec, rule, inputs.family_rules)]
            + ([hand_coded_chromosome(layout, HandCodedRule())] if second else [])
        )
        hand_validation = validate(validated, hand_genes, seeds)
        hand_numbers = _validation_summary(hand_validation, 0)
        threshold_key = "measure_ii" if members[0].run.measure == "II" else "measure_i"
        threshold = hand_numbers[threshold_key]
        sampled = members[0].run.group in ("basic", "seeded") and members[0].run.measure == "I"
        if budget.reach_every and sampled:
            hand_selection[config] = hand_coded_score(spec, rule, picking, hand_genes[0])
        for b, r in enumerate(members):
            replayed = evaluate(r.run.spec, r.best_chromosome[None], r.best_generation_seed)
            selection = picked[b][1]
            runs[r.run.key] = {
                "experiment_id": r.experiment_id,
                "seed": r.run.seed,
                "generations": int(r.best.size),
                "evaluations": r.evaluations,
                "best_fitness": r.best_fitness,
                "best_generation": r.best_generation,
                "best_index": r.best_index,
                "final_generation_best": float(r.best[-1]),
                "final_generation_mean": float(r.mean[-1]),
                "best_survival": float(np.mean([t == "running" for t in r.best_termination])),
                "replay_reproduces_stored_fitness": bool(replayed.fitness[0] == r.best_fitness),
                "generations_to_hand_coded": analysis.generations_to(r.best, threshold),
                "generations_to_half_hand_coded": analysis.generations_to(r.best, threshold / 2),
                "validation": _validation_summary(validation, b),
            }
            if second:
                runs[r.run.key]["selection"] = selection.describe() if selection else None
                runs[r.run.key]["stored_best_validation"] = _validation_summary(
                    validation, len(members) + b
                )
            if config in hand_selection:
                reach_rows[r.run.key] = reach(r, hand_selection[config], picking)
        keyed = [runs[r.run.key] for r in members]
        configs[config] = {
            "group": members[0].run.group,
            "behaviours": list(members[0].run.behaviours),
            "degree": members[0].run.degree,
            "measure": members[0].run.measure,
            "genes": layout.n_genes,
            "seeds": [r.run.seed for r in members],
            "runs": [r.run.key for r in members],
            "best_fitness": _stats([k["best_fitness"] for k in keyed]),
            "validation_i": _stats([k["validation"]["measure_i"] for k in keyed]),
            "validation_ii": _stats([k["validation"]["measure_ii"] for k in keyed]),
            "survival": _stats([k["validation"]["survival"] for k in keyed]),
            "family_share": {
                f: float(np.mean([k["validation"]["family_share"][f] for k in keyed]))
                for f in FAMILIES
            },
            "generations_to_hand_coded": [k["generations_to_hand_coded"] for k in keyed],
            "generations_to_half_hand_coded": [k["generations_to_half_hand_coded"] for k in keyed],
            "beats_hand_coded": sum(
                k["validation"][threshold_key] > hand_numbers[threshold_key] for k in keyed
            ),
            "hand_coded": hand_numbers,
        }
        if second:
            configs[config]["hand_coded_untuned"] = _validation_summary(hand_validation, 1)
            configs[config]["validation_i_values"] = [k["validation"]["measure_i"] for k in keyed]
            configs[config]["validation_ii_values"] = [k["validation"]["measure_ii"] for k in keyed]
        if third:  # per seed and episode, for the paired analyses (server/study/third_edition)
            configs[config]["validation_i_episodes"] = episode_values(
                validation, slice(0, len(members))
            )
            hand_episodes = episode_values(hand_validation, slice(0, 1))
            configs[config]["hand_coded_i_episodes"] = hand_episodes[0]
        curves[config] = {
            "best": analysis.band([r.best for r in members]),
            "mean": analysis.band([r.mean for r in members]),
        }

    main = {k: v for k, v in runs.items() if not k.startswith("seeded/")}
    data: dict[str, Any] = {
        "budget": budget.describe(),
        "study_seed": STUDY_SEED,
        "validation_episodes": len(seeds),
        "hand_coded_rule": asdict(rule),
        "runs": main,
        "configs": {k: v for k, v in configs.items() if v["group"] != "seeded"},
        "random_baseline": _random_baseline(budget, results, environments),
        "generality": [
            f"generality/{combination_code(c)}"
            for c in generality_combinations()
            if f"generality/{combination_code(c)}" in configs
        ],
        "scaling": [
            {"label": label, "config": config, "behaviours": n, "degree": p}
            for label, config, n, p in scaling_configs()
            if config in configs
        ],
        "totals": {
            "runs": len(results),
            "evaluations": sum(r.evaluations for r in results.values()),
            "robot_steps_budget": sum(r.run.spec.robot_steps() for r in results.values()),
        },
    }
    if second:
        data |= _second_edition(budget, inputs, runs, configs, reach_rows, rule, layout_of=results)
    if budget.deaths_episodes and "basic/I" in by_config:
        basic = by_config["basic/I"]
        data["deaths"] = deaths_numbers(
            basic[0].run.spec,
            {r.run.key: reported_genes[r.run.key] for r in basic},
            baseline_chromosome(basic[0].run.spec, rule, inputs.family_rules),
            budget.deaths_episodes,
        )
    analysed = _analysed_run(results, runs)
    genes = reported_genes[analysed.run.key]
    analysed_spec = environments.spec(analysed.run.spec)
    traces = [replay(analysed_spec, genes, s) for s in seeds[:ANALYSIS_EPISODES]]
    data["analysis"] = _analysis(analysed, traces, genes)
    if second:
        data["analysis"]["organiser"] = "the run's reported organiser (its selection's winner)"
    if third:
        data["validation"] = environments.describe()
    return StudyNumbers(
        data=data,
        curves=curves,
        traces=traces,
        analysed=analysed,
        analysed_chromosome=genes,
        reported=reported_genes,
    )


def _second_edition(
    budget: Budget,
    inputs: SearchInputs,
    runs: Mapping[str, Any],
    configs: Mapping[str, Any],
    reach_rows: Mapping[str, dict[str, Any] | None],
    rule: HandCodedRule,
    layout_of: Mapping[str, RunResult],
) -> dict[str, Any]:
    """data.json's sections about the search (second edition only)."""
    basic = {k: v for k, v in reach_rows.items() if k.startswith("basic/")}
    seeded_config = "seeded/I"
    any_basic = min(
        (r for r in layout_of.values() if r.run.group == "basic"), key=lambda r: r.run.seed
    )
    hand = baseline_chromosome(any_basic.run.spec, rule, inputs.family_rules)
    return {
        "edition": budget.edition,
        "streams": THIRD_STREAMS_NOTE if budget.edition >= 3 else STREAMS_NOTE,
        "selection": {
            "k": budget.selection_candidates,
            "from_last_generations": budget.selection_generations,
            "episodes": budget.selection_episodes,
            "environments": "selection",
            "rule": "candidates: the stored best, then the fittest distinct chromosomes of the "
            "last generations; each scored with its run's measure on the same selection "
            "environments; the highest is reported (the stored best on a tie)",
            **winners_curse(runs),
        },
        "hand_coded_tuning": inputs.rule_tuning.describe() if inputs.rule_tuning else None,
        "tuning": inputs.tuning,
        "reach": reach_summary(budget, basic),
        "seeded": seeded_numbers(
            budget,
            inputs.seeded,
            hand,
            {k: runs[k]["validation"] for k in inputs.seeded},
            reach_rows,
            configs[seeded_config]["hand_coded"] if seeded_config in configs else {},
            inputs.seeding_supported,
        ),
    }


def _random_baseline(
    budget: Budget, results: Mapping[str, RunResult], environments: ValidationEnvironments
) -> dict[str, Any]:
    """Random organisers of the quartet: their mean, and the best of them picked on the
    environment of generation 0 of the first basic measure-I run (one generation of random
    search), both validated."""
    basic = min(
        (r for r in results.values() if r.run.group == "basic" and r.run.measure == "I"),
        key=lambda r: r.run.seed,
    )
    spec: ExperimentSpec = basic.run.spec
    layout = genome_layout(spec.organiser)
    chromosomes = random_chromosomes(
        layout, spec.ga, budget.random_organisers, STUDY_SEED, gene_ranges(spec)
    )
    first_environment = generation_seed(spec.seed, 0)
    picked = int(np.argmax(evaluate(spec, chromosomes, first_environment).fitness))
    validation = validate(environments.spec(spec), chromosomes, environments.seeds)
    return {
        "organisers": budget.random_organisers,
        "mean": {
            "measure_i": float(validation.measure_i.mean()),
            "measure_ii": float(validation.measure_ii.mean()),
            "survival": float(validation.survival.mean()),
        },
        "picked": _validation_summary(validation, picked),
    }


def _analysed_run(results: Mapping[str, RunResult], runs: Mapping[str, Any]) -> RunResult:
    """The basic measure-I run whose best organiser validated best."""
    basic = [r for r in results.values() if r.run.group == "basic" and r.run.measure == "I"]
    return max(basic, key=lambda r: (runs[r.run.key]["validation"]["measure_i"], -r.run.seed))


def _analysis(run: RunResult, traces: list[Trace], chromosome: np.ndarray) -> dict[str, Any]:
    layout = genome_layout(run.run.spec.organiser)
    codes = list(layout.behaviours)
    return {
        "run": run.run.key,
        "experiment_id": run.experiment_id,
        "episodes": len(traces),
        "utilities_recomputed_match": all(
            analysis.utilities_match_trace(layout, chromosome, t) for t in traces
        ),
        "behaviour_use": [asdict(u) for u in analysis.behaviour_use(traces, codes)],
        "switches": [asdict(s) for s in analysis.switches(traces, codes)[:10]],
        "dominant_terms": {
            code: [asdict(t) for t in terms]
            for code, terms in analysis.dominant_terms(layout, chromosome, traces).items()
        },
        "abstract_variables": render_abstract_variables(layout, chromosome),
        "quartet": list(QUARTET),
    } | ({"scaled_variables": legend} if (legend := scaled_variable_legend(layout)) else {})
