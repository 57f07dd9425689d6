"""What the study costs, in robot-steps (one robot simulated for one time step), known from
its plan before anything runs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from core.study.baselines import rule_grid
from core.study.budgets import Budget
from core.study.plan import StudyRun

#: Measured throughput of the rollout kernel (robot-steps per second on one core).
ROBOT_STEPS_PER_CORE_S = 1.8e6
#: The oracle's headroom arms (server/study/oracle.py): quartet, 1112, no moving obstacles,
#: avoiding obstacles; all but 1112 validate the basic runs' organisers.
ORACLE_ARMS = 4
#: Look-ahead robot-steps per executed step of the oracle at its defaults (horizon 0.5 s,
#: a decision every 5 steps): 270-275 measured on the quartet (docs/MODEL.md sect. 13). They
#: run at about 1.1e6 per CPU second, the rate above's order, so they are counted as such.
ORACLE_LOOK_AHEAD_PER_STEP = 280


def _evaluations(run: StudyRun, organisers: int, episodes: int) -> int:
    """Robot-steps of evaluating `organisers` chromosomes on `episodes` environments."""
    ev = run.spec.evaluation
    return organisers * episodes * ev.copies * ev.steps


def study_cost(
    budget: Budget,
    runs: Sequence[StudyRun],
    tuning_runs: Sequence[StudyRun] = (),
    seeded_runs: Sequence[StudyRun] = (),
    cores: int = 2,
    comparison_runs: Sequence[StudyRun] = (),
) -> dict[str, Any]:
    """Upper bounds of the robot-steps of every part (a run that stops at its fitness
    threshold takes fewer), and the hours they take at ROBOT_STEPS_PER_CORE_S on `cores`."""
    k = budget.selection_candidates
    selected = [*runs, *seeded_runs]
    configs: dict[str, list[StudyRun]] = {}
    for run in [*runs, *seeded_runs]:
        configs.setdefault(run.config, []).append(run)
    # Per configuration: each run's reported organiser (and its stored best when a selection
    # may pick another), the re-tuned and the first-edition hand-coded organisers.
    per_run = 2 if k > 1 else 1
    hand = 2 if budget.baseline_tuning_episodes or budget.baseline_search else 1
    validation = sum(
        _evaluations(members[0], per_run * len(members) + hand, budget.validation_episodes)
        for members in configs.values()
    )
    basic_i = [r for r in runs if r.group == "basic" and r.measure == "I"]
    parts = {
        "evolution": sum(r.spec.robot_steps() for r in runs),
        "seeded_evolution": sum(r.spec.robot_steps() for r in seeded_runs),
        "tuning_evolution": sum(r.spec.robot_steps() for r in tuning_runs),
        "selection": sum(_evaluations(r, k, budget.selection_episodes) for r in selected)
        if k > 1
        else 0,
        "tuning_scoring": sum(
            _evaluations(r, k, budget.tuning.selection_episodes)
            + _evaluations(r, 1, budget.tuning.score_episodes)
            for r in tuning_runs
        )
        if budget.tuning
        else 0,
        "validation": validation,
        "baseline_tuning": _evaluations(runs[0], len(rule_grid()), budget.baseline_tuning_episodes)
        if budget.baseline_tuning_episodes and runs
        else 0,
        "reach": sum(
            _evaluations(r, -(-r.spec.ga.generations // budget.reach_every) + 2,
                         budget.selection_episodes)
            for r in [*basic_i, *seeded_runs]
        )
        if budget.reach_every
        else 0,
        "random_baseline": _evaluations(runs[0], budget.random_organisers,
                                        budget.validation_episodes + 1)
        if runs
        else 0,
    }  # fmt: skip
    if budget.baseline_search is not None:  # third edition: the family re-tuned per combination
        from core.study.baseline_search import baseline_search_plan  # late: it imports plan

        parts["baseline_search"] = sum(j.planned_robot_steps for j in baseline_search_plan(budget))
    if budget.search_comparison is not None:  # third edition: the GA against CMA-ES
        c = budget.search_comparison
        checkpoints = -(-c.generations // c.score_every) + 1  # the last generation added
        parts["search_comparison_evolution"] = sum(r.spec.robot_steps() for r in comparison_runs)
        parts["search_comparison_scoring"] = sum(
            _evaluations(r, checkpoints, c.selection_episodes) for r in comparison_runs
        ) + (_evaluations(runs[0], 1, c.selection_episodes) if runs else 0)
    if budget.oracle_episodes and runs:  # third edition: the headroom to the oracle
        ev = runs[0].spec.evaluation
        executed = ORACLE_ARMS * budget.oracle_episodes * ev.copies * ev.steps
        organisers = (ORACLE_ARMS - 1) * (len(budget.basic_seeds) + 1) + (
            len(budget.generality_seeds) + 1
        )
        parts["oracle_look_ahead"] = executed * ORACLE_LOOK_AHEAD_PER_STEP
        parts["oracle_validation"] = executed + _evaluations(
            runs[0], organisers, budget.oracle_episodes
        )
    if budget.deaths_episodes and runs:  # third edition: basic/I traced, in two arenas
        parts["deaths"] = 2 * _evaluations(
            runs[0], len(budget.basic_seeds) + 1, budget.deaths_episodes
        )
    total = sum(parts.values())
    return {
        "robot_steps": parts,
        "total_robot_steps": total,
        "robot_steps_per_core_s": ROBOT_STEPS_PER_CORE_S,
        "cores": cores,
        "estimated_hours": round(total / (ROBOT_STEPS_PER_CORE_S * cores) / 3600, 2),
    }
