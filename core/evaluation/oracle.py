"""The oracle organiser: a greedy look-ahead over the behaviour set, with the future known.

The moving obstacles' motion does not depend on the evaluated robots (docs/MODEL.md sect. 7),
so their whole future is known before a robot moves. Every `every` steps the oracle simulates,
from the robot's exact state and against that future, plans of at most one switch ("a for d
steps, then b to the horizon"; for a task behaviour also "a for d steps, then stop") and
executes the first behaviour of the best (docs/MODEL.md sect. 13): a plan must survive the
horizon and then be able to stop, holding the charger, without a collision and on its battery;
among those, the most task credit (the spec's `evaluation.task_credit`), then progress sooner,
then the reach it sets up, then the fuller battery. A charge, once begun (below `charge_below`
or when no task plan is viable for lack of battery), is held until the battery is full or
suffices for the rest of the episode. With `evaluation.obstacles_avoid: robots` the obstacles
react to the robot, so the look-ahead steps them too.

Every step, real or looked ahead, is `core.evaluation.advance2.advance_robot`, kernel 2's own
step: there is no second copy of the physics (the oracle forced to one behaviour reproduces
the rollout of an organiser that always picks it, bit for bit). Kernel 2 only: a spec on
kernel 1 is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.behaviours.registry import BEHAVIOURS
from core.evaluation.evaluate import (
    EvaluationResult,
    moving_obstacle_starts,
    start_poses,
    trajectory,
    trajectory_shape,
    world_for,
)
from core.evaluation.oracle_kernel import _oracle_rollout
from core.evaluation.organiser import OrganiserTables, genome_layout
from core.rng import STREAM_ROBOT, stream_keys
from core.spec import ExperimentSpec
from core.um.utility import LANES, utility_plan

#: The entropy of the oracle's own robot streams (it has no chromosome to key them on).
ORACLE_ENTROPY = 0x4F52434C  # "ORCL"


@dataclass(frozen=True)
class OracleCost:
    """What the look-ahead cost, per robot: decisions taken and robot-steps simulated."""

    decisions: np.ndarray  # (N_e,)
    simulated: np.ndarray  # (N_e,) robot-steps simulated in look-aheads (not the real ones)
    executed: np.ndarray  # (N_e,) robot-steps of the episode itself

    @property
    def steps_per_decision(self) -> float:
        return float(self.simulated.sum() / max(int(self.decisions.sum()), 1))


def oracle_keys(generation_seed: int, copies: int) -> np.ndarray:
    """The oracle robots' random streams (for B1.2 and B2.3): keyed on the episode seed."""
    return stream_keys((int(generation_seed), ORACLE_ENTROPY), STREAM_ROBOT, copies)


def oracle_evaluate(
    spec: ExperimentSpec,
    generation_seed: int,
    horizon_s: float = 0.5,
    every: int = 1,
    charge_below: float = 0.0,
    force: int = -1,
    keys: np.ndarray | None = None,
) -> tuple[EvaluationResult, OracleCost]:
    """The oracle organiser's evaluation of one episode (all N_e copies) under `spec`.

    horizon_s: look-ahead length; every: steps between decisions (the choice is held
    between them); charge_below: also start charging below this battery level (0: only
    when the task behaviours' look-ahead would leave too little to stop and charge);
    force >= 0: always the behaviour of that index (no look-ahead; for tests); keys: the
    robots' stream keys (default `oracle_keys`)."""
    ev = spec.evaluation
    if ev.kernel != 2:
        raise ValueError(
            "the oracle runs on kernel 2 only (evaluation.kernel = 2); kernel 1 is kept to "
            "replay stored experiments"
        )
    horizon = round(horizon_s / ev.dt_s)
    if horizon < 1 or every < 1:
        raise ValueError(
            f"horizon_s={horizon_s} and every={every} must give at least one step each; "
            f"raise them (dt_s = {ev.dt_s})"
        )
    if not 0.0 <= charge_below <= 1.0:
        raise ValueError(f"charge_below={charge_below} must lie in [0, 1]")
    layout = genome_layout(spec.organiser)
    tables = OrganiserTables.from_layout(layout)
    n_available = len(layout.behaviours)
    if not -1 <= force < n_available:
        raise ValueError(f"force={force} is not -1 or an index of {layout.behaviours}")
    chargers = [i for i, c in enumerate(layout.behaviours) if BEHAVIOURS[c].family == "charge"]
    world = world_for(spec)
    moving_starts, moving_keys = moving_obstacle_starts(spec, int(generation_seed))
    avoiding = ev.obstacles_avoid == "robots"
    if avoiding:
        trajectories = np.zeros((1, *trajectory_shape(spec)))
    else:
        trajectories = np.array(trajectory(spec, int(generation_seed)))[None]
    copies = ev.copies
    fitness = np.zeros(copies)
    reason = np.zeros(copies, dtype=np.int8)
    termination_step = np.zeros(copies, dtype=np.int64)
    behaviour_steps = np.zeros((copies, n_available), dtype=np.int64)
    decisions = np.zeros(copies, dtype=np.int64)
    simulated = np.zeros(copies, dtype=np.int64)
    n_util = layout.n_utilities
    organiser = (
        np.zeros((max(n_util, 1), layout.n_monomials)),
        np.zeros((max(n_util, 1), 3)),
        np.zeros(max(n_util, 1)),
        np.zeros((layout.n_monomials, LANES)),
        utility_plan(layout.monomial_vars),
        layout.state_scale,
        layout.state_offset,
        np.zeros(world.robot.n_sensors + 1 + n_util),
        np.zeros(max(n_util, LANES)),
    )
    _oracle_rollout(
        *organiser,
        tables.behaviour_ids,
        tables.utility_slots,
        tables.is_task,
        chargers[0] if chargers else -1,
        copies,
        start_poses(spec, int(generation_seed)),
        oracle_keys(generation_seed, copies) if keys is None else np.asarray(keys, np.uint64),
        trajectories,
        ev.steps,
        ev.dt_s / ev.battery_life_s,
        ev.charging != "while_moving",
        ev.task_credit != "path",
        ev.charging == "at_rest_no_drain",
        ev.task_credit == "own_motion_carried",
        world.drive,
        world.behaviour,
        world.geometry,
        horizon,
        int(every),
        int(force),
        float(charge_below),
        avoiding,
        moving_starts,
        moving_keys,
        fitness,
        reason,
        termination_step,
        behaviour_steps,
        decisions,
        simulated,
    )
    combined = fitness.sum() if ev.fitness_measure == "sum" else fitness.min()
    executed = behaviour_steps.sum(axis=1)
    share = behaviour_steps.sum(axis=0) / max(int(executed.sum()), 1)
    result = EvaluationResult(
        fitness=np.array([combined]),
        copy_fitness=fitness[None, :],
        termination=reason[None, :],
        termination_step=termination_step[None, :],
        behaviour_share=share[None, :],
        behaviours=layout.behaviours,
    )
    return result, OracleCost(decisions=decisions, simulated=simulated, executed=executed)
