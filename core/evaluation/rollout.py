"""The fused rollout kernel: sense, organise, behave, drive, for every robot and step.

Evaluated robots never interact (the moving obstacles are precomputed), so the kernel runs
robot by robot, each to the end of its evaluation; a robot's result cannot depend on which
others share the call. The same per-robot functions back `core.sim.env.KheperaVectorEnv`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.behaviours import memory as mem_cols
from core.behaviours.avoid import grazing, rotate_away_recede, rotate_away_stop
from core.behaviours.charge import delayed_linear_charge, exponential_charge
from core.behaviours.registry import BehaviourId
from core.behaviours.scout import rotational_scout, seeking_scout
from core.behaviours.wander import drunkards_walk, straight_wander
from core.sim import state as s
from core.sim.drive import advance_speeds, at_rest_through_step, drive_step_at
from core.sim.env import (
    BATTERY_DEPLETED,
    COLLIDED_MOVING_OBSTACLE,
    COLLIDED_WALL_OR_OBSTACLE,
    EMPTY_BATTERY,
    RUNNING,
)
from core.sim.sensors import HIT_MOVING_OBSTACLE, HIT_NOTHING, scratch_size, sense
from core.um.utility import (
    LANES,
    evaluate_quadratic,
    evaluate_quadratic_lanes,
    evaluate_utilities,
    quadratic_lanes,
    utility_plan,
    write_abstract_variables,
)

_B11 = int(BehaviourId.STRAIGHT_WANDER)
_B12 = int(BehaviourId.DRUNKARDS_WALK)
_B21 = int(BehaviourId.ROTATE_AWAY_STOP)
_B22 = int(BehaviourId.ROTATE_AWAY_RECEDE)
_B23 = int(BehaviourId.GRAZING)
_B31 = int(BehaviourId.EXPONENTIAL_CHARGING)
_B32 = int(BehaviourId.DELAYED_LINEAR_CHARGING)
_B41 = int(BehaviourId.ROTATIONAL_SCOUTING)


@njit(cache=True, inline="always", error_model="numpy")
def charged_energy(behaviour_id, energy, steps_before, dt_s, bp):  # type: ignore[no-untyped-def]
    """The battery after one charging step of B3.1 or B3.2 (steps_before: the activation's
    charging steps so far, which B3.2's delay counts)."""
    if behaviour_id == _B31:
        return exponential_charge(energy, dt_s, bp)
    return delayed_linear_charge(energy, steps_before, dt_s, bp)


@njit(cache=True, nogil=True, error_model="numpy")  # heartbeats go on meanwhile
def rollout(  # type: ignore[no-untyped-def]
    # organiser, per individual b: coefficients[b] (n_util, n_mono), abstract[b] (n_util, 3)
    coefficients,
    abstract,
    monomial_vars,
    # affine map of S0.., E before the polynomial (applied only when scaled is True)
    state_scale,
    state_offset,
    scaled,
    behaviour_ids,
    utility_slots,
    is_task,
    # robots: robot r is individual r // copies, copy r % copies
    copies,
    starts,
    keys,
    trajectories,
    env_index,
    steps,
    drain,
    charge_at_rest,
    own_motion_credit,
    # world
    dv,
    bp,
    geometry,
    # outputs per robot
    fitness,
    reason,
    termination_step,
    behaviour_steps,
    # trace (only written when trace is True): per robot and step
    trace,
    trace_poses,
    trace_active,
    trace_utilities,
    trace_abstract,
    trace_battery,
    trace_sensors,
):
    n_robots = keys.shape[0]
    n_sensors = geometry[0].shape[0]
    n_available = behaviour_ids.shape[0]
    n_util = coefficients.shape[1]
    first_abstract = n_sensors + 1
    dt = dv[0]
    # Row 0: the robot; row 1: the shadow drive of own-motion credit (speeds and integrals).
    state = np.zeros((2, s.N_COLUMNS))
    memory = np.zeros(mem_cols.N_COLUMNS)
    sensors = np.zeros(n_sensors)
    z = np.zeros(first_abstract + n_util)
    utilities = np.zeros(max(n_util, LANES))
    lanes = np.zeros((coefficients.shape[2], LANES))
    quadratic = 0 < n_util <= LANES and monomial_vars.shape[1] <= 2
    near = np.empty(scratch_size(geometry, trajectories.shape[2]), dtype=np.int64)
    plan = utility_plan(monomial_vars)

    for r in range(n_robots):
        b = r // copies
        c = r % copies
        coef = coefficients[b]
        if quadratic:
            quadratic_lanes(coef, lanes)
        abst = abstract[b]
        traj = trajectories[env_index[b]]
        key = keys[r]
        state[0, :] = 0.0
        state[0, s.X] = starts[c, 0]
        state[0, s.Y] = starts[c, 1]
        state[0, s.HEADING] = starts[c, 2]
        state[0, s.BATTERY] = 1.0
        memory[:] = 0.0
        earned = 0.0
        active = -1
        t_active = 0.0
        charge_steps = 0  # charging steps of the current activation (B3.2's delay)
        reason[r] = RUNNING
        termination_step[r] = -1
        for a in range(n_available):
            behaviour_steps[r, a] = 0
        # cos and sin of the heading: the sensors read with them, the next drive step too.
        cos_h = math.cos(state[0, s.HEADING])
        sin_h = math.sin(state[0, s.HEADING])
        sense(
            state[0, s.X],
            state[0, s.Y],
            cos_h,
            sin_h,
            n_sensors,
            geometry,
            traj,
            0,
            traj.shape[1],
            -1,
            sensors,
            near,
        )
        if trace:
            trace_poses[r, 0, 0] = state[0, s.X]
            trace_poses[r, 0, 1] = state[0, s.Y]
            trace_poses[r, 0, 2] = state[0, s.HEADING]
            trace_battery[r, 0] = 1.0

        for t in range(steps):
            # State variables: sensors, battery, abstract variables (eq. 9) of the active one.
            # The trace records the raw sensors and battery; the polynomial sees them scaled.
            if scaled:
                for j in range(n_sensors + 1):
                    raw = sensors[j] if j < n_sensors else state[0, s.BATTERY]
                    z[j] = raw * state_scale[j] + state_offset[j]
            else:
                for j in range(n_sensors):
                    z[j] = sensors[j]
                z[n_sensors] = state[0, s.BATTERY]
            active_slot = utility_slots[active] if active >= 0 else -1
            write_abstract_variables(abst, active_slot, t_active, z, first_abstract)
            if quadratic:
                evaluate_quadratic_lanes(z, plan, lanes, utilities)
            elif plan[3] <= 2:
                evaluate_quadratic(z, plan, coef, utilities)
            else:
                evaluate_utilities(z, plan, coef, utilities)
            # Arbitration: the highest utility wins; ties go to the earlier-listed behaviour.
            best = 0
            best_value = -np.inf
            for a in range(n_available):
                slot = utility_slots[a]
                value = utilities[slot] if slot >= 0 else 0.0
                if value > best_value:
                    best_value = value
                    best = a
            if best != active:
                active = best
                t_active = 0.0
                charge_steps = 0
                if own_motion_credit and is_task[active]:
                    state[1, :] = 0.0  # the shadow starts at rest at each task activation
            if trace:
                trace_active[r, t] = active
                for a in range(n_available):
                    slot = utility_slots[a]
                    trace_utilities[r, t, a] = utilities[slot] if slot >= 0 else 0.0
                for u in range(n_util):
                    trace_abstract[r, t, u] = z[first_abstract + u]
                for j in range(n_sensors):
                    trace_sensors[r, t, j] = sensors[j]

            # The active behaviour's wheel references; charging ones stand still and
            # `charged_energy` gives what their step adds. Dispatched here, not in a function
            # of its own: passing the arrays through one costs 6 atomic NRT calls per step
            # (numba's reference-count pruning gives up on the branches).
            behaviour_id = behaviour_ids[active]
            left = 0.0
            right = 0.0
            charging = False
            if behaviour_id == _B11:
                left, right = straight_wander(bp)
            elif behaviour_id == _B12:
                left, right = drunkards_walk(t_active, dt, memory, key, bp)
            elif behaviour_id == _B21:
                left, right = rotate_away_stop(sensors, bp)
            elif behaviour_id == _B22:
                left, right = rotate_away_recede(sensors, bp)
            elif behaviour_id == _B23:
                left, right = grazing(sensors, memory, key, bp)
            elif behaviour_id in (_B31, _B32):
                charging = True
            elif behaviour_id == _B41:
                left, right = rotational_scout(bp)
            else:
                left, right = seeking_scout(t_active, bp)
            speed_before = state[0, s.SPEED]
            turn_before = state[0, s.TURN_RATE]
            mean_speed = drive_step_at(state, 0, left, right, dv, cos_h, sin_h)
            if is_task[active]:
                if own_motion_credit:
                    # The drive is linear: the actual motion is the free response of the
                    # state at activation plus the forced response of this behaviour's own
                    # references, which the shadow (started at rest) computes. Credit the
                    # forward motion both agree on: never momentum, never backwards.
                    own_speed, _ = advance_speeds(state, 1, left, right, dv)
                    earned += max(0.0, min(own_speed, mean_speed)) * dt
                else:
                    earned += abs(mean_speed) * dt
            # Charging gains energy only at rest (or, first edition, whenever it is active);
            # a charging robot that is still moving drains like any other.
            if charging and (
                not charge_at_rest
                or at_rest_through_step(
                    speed_before, turn_before, state[0, s.SPEED], state[0, s.TURN_RATE], dv
                )
            ):
                state[0, s.BATTERY] = charged_energy(
                    behaviour_ids[active], state[0, s.BATTERY], charge_steps, dt, bp
                )
                charge_steps += 1
            else:
                state[0, s.BATTERY] = max(0.0, state[0, s.BATTERY] - drain)
            behaviour_steps[r, active] += 1
            t_active += dt

            cos_h = math.cos(state[0, s.HEADING])
            sin_h = math.sin(state[0, s.HEADING])
            hit = sense(
                state[0, s.X],
                state[0, s.Y],
                cos_h,
                sin_h,
                n_sensors,
                geometry,
                traj,
                t + 1,
                traj.shape[1],
                -1,
                sensors,
                near,
            )
            if trace:
                trace_poses[r, t + 1, 0] = state[0, s.X]
                trace_poses[r, t + 1, 1] = state[0, s.Y]
                trace_poses[r, t + 1, 2] = state[0, s.HEADING]
                trace_battery[r, t + 1] = state[0, s.BATTERY]
            if hit != HIT_NOTHING:
                reason[r] = (
                    COLLIDED_MOVING_OBSTACLE
                    if hit == HIT_MOVING_OBSTACLE
                    else COLLIDED_WALL_OR_OBSTACLE
                )
            elif state[0, s.BATTERY] <= EMPTY_BATTERY:
                reason[r] = BATTERY_DEPLETED
            if reason[r] != RUNNING:
                termination_step[r] = t + 1
                break
        fitness[r] = earned
