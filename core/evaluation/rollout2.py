"""Kernel 2 (`evaluation.kernel: 2`, the default): kernel 1's rollout with less work per step.

The same model, robot by robot, step by step, as `core.evaluation.rollout.rollout` (kernel 1,
kept unchanged so that experiments stored before kernel 2 replay exactly). It differs in
three places, each of which may change results in the last bits:

- sensing is `core.sim.sensors2.sense_v2`: the robot's 40 rays are the SIMD lanes of
  branch-free loops, one near object at a time (kernel 1: sensor by sensor, with branches);
- the heading's sine and cosine are computed once per step, at the unwrapped heading +
  dtheta, and serve both the step's arc and the next step's sensing (kernel 1: four libm
  calls per step, the next step's two at the wrapped heading);
- an abstract variable's exp(-|b3| t_active) is a running product of exp(-|b3| dt), reset
  to 1 at each activation (kernel 1: one exp per step).

The polynomial, behaviours, drive equations, credit and battery are kernel 1's code; only
kernel 2 implements the third-edition model (`evaluation.charging: at_rest_no_drain`,
`evaluation.task_credit: own_motion_carried`), which kernel 1's specs refuse.
tests/core/evaluation/test_kernels.py bounds the difference and pins kernel 2's determinism.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.behaviours import memory as mem_cols
from core.behaviours.avoid import grazing, rotate_away_recede, rotate_away_stop
from core.behaviours.scout import rotational_scout, seeking_scout
from core.behaviours.wander import drunkards_walk, straight_wander
from core.evaluation.rollout import (
    _B11,
    _B12,
    _B21,
    _B22,
    _B23,
    _B31,
    _B32,
    _B41,
    charged_energy,
)
from core.sim import state as s
from core.sim.drive import advance_speeds, at_rest_through_step, wrap_angle
from core.sim.env import (
    BATTERY_DEPLETED,
    COLLIDED_MOVING_OBSTACLE,
    COLLIDED_WALL_OR_OBSTACLE,
    EMPTY_BATTERY,
    RUNNING,
)
from core.sim.sensors import HIT_MOVING_OBSTACLE, HIT_NOTHING, scratch_size
from core.sim.sensors2 import N_WORK_ROWS, ray_table, sense_v2
from core.um.utility import (
    LANES,
    evaluate_quadratic,
    evaluate_quadratic_lanes,
    evaluate_utilities,
    quadratic_lanes,
    utility_plan,
)


@njit(cache=True, inline="always", error_model="numpy")
def drive_step_v2(state, ref_left, ref_right, dv, cos_heading, sin_heading):  # type: ignore[no-untyped-def]
    """`core.sim.drive.drive_step_at` for row 0, returning (mean speed, cos and sin of the
    new heading): one sine and cosine of heading + dtheta serve the arc and the next step."""
    dt = dv[0]
    mean_speed, mean_turn = advance_speeds(state, 0, ref_left, ref_right, dv)
    heading = state[0, s.HEADING]
    dtheta = mean_turn * dt
    sin_after = math.sin(heading + dtheta)
    cos_after = math.cos(heading + dtheta)
    if abs(dtheta) < 1e-9:
        state[0, s.X] += mean_speed * dt * cos_heading
        state[0, s.Y] += mean_speed * dt * sin_heading
    else:
        radius = mean_speed / mean_turn
        state[0, s.X] += radius * (sin_after - sin_heading)
        state[0, s.Y] -= radius * (cos_after - cos_heading)
    state[0, s.HEADING] = wrap_angle(heading + dtheta)
    return mean_speed, cos_after, sin_after


@njit(cache=True, nogil=True, error_model="numpy")  # heartbeats go on meanwhile
def rollout_v2(  # type: ignore[no-untyped-def]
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
    # third edition: no drain while a charger stops; the task shadow carried across steps
    charger_never_drains,
    carry_task_response,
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
    table = ray_table(geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    plan = utility_plan(monomial_vars)
    decay = np.zeros(max(n_util, 1))  # exp(-|b3| dt) per utility behaviour

    for r in range(n_robots):
        b = r // copies
        c = r % copies
        coef = coefficients[b]
        if quadratic:
            quadratic_lanes(coef, lanes)
        abst = abstract[b]
        for u in range(n_util):
            decay[u] = math.exp(-abs(abst[u, 2]) * dt)
        expo = 1.0  # exp(-|b3| t_active) of the active behaviour, as a running product
        traj = trajectories[env_index[b]]
        key = keys[r]
        state[0, :] = 0.0
        state[0, s.X] = starts[c, 0]
        state[0, s.Y] = starts[c, 1]
        state[0, s.HEADING] = starts[c, 2]
        state[0, s.BATTERY] = 1.0
        state[1, :] = 0.0  # the shadow of the task behaviours' own response starts at rest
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
        sin_h = math.sin(state[0, s.HEADING])
        cos_h = math.cos(state[0, s.HEADING])
        sense_v2(
            state[0, s.X],
            state[0, s.Y],
            cos_h,
            sin_h,
            n_sensors,
            geometry,
            traj,
            0,
            traj.shape[1],
            sensors,
            near,
            table,
            work,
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
            for u in range(n_util):
                z[first_abstract + u] = abst[u, 0] + abst[u, 1] * expo if u == active_slot else 0.0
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
                expo = 1.0
                charge_steps = 0
                if own_motion_credit and is_task[active] and not carry_task_response:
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
            mean_speed, cos_h, sin_h = drive_step_v2(state, left, right, dv, cos_h, sin_h)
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
            elif carry_task_response:
                # Not a task step: the task behaviours' response evolves freely (zero
                # references), so the momentum they built is still theirs when they resume.
                advance_speeds(state, 1, 0.0, 0.0, dv)
            # Charging gains energy only at rest (or, first edition, whenever it is active);
            # before that a charging robot drains like any other (second edition) or neither
            # drains nor gains (third: "in all but the battery charging behaviors", Sect. V-B).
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
            elif not (charging and charger_never_drains):
                state[0, s.BATTERY] = max(0.0, state[0, s.BATTERY] - drain)
            behaviour_steps[r, active] += 1
            t_active += dt
            slot_now = utility_slots[active]
            if slot_now >= 0:
                expo *= decay[slot_now]

            hit = sense_v2(
                state[0, s.X],
                state[0, s.Y],
                cos_h,
                sin_h,
                n_sensors,
                geometry,
                traj,
                t + 1,
                traj.shape[1],
                sensors,
                near,
                table,
                work,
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
