"""Kernel 2's steps of one robot: `advance_robot`, which the rollout
(`core.evaluation.rollout2.rollout_v2`) and the oracle organiser (`core.evaluation.oracle`)
share, so that there is one copy of the physics. Its body is kernel 2's step loop, unchanged:
the pinned digests of tests/core/evaluation/test_pinned_results.py hold.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
from core.sim.obstacles import obstacles_step
from core.sim.sensors import HIT_MOVING_OBSTACLE, HIT_NOTHING
from core.sim.sensors2 import arena, sense_arena
from core.um.utility import (
    evaluate_quadratic,
    evaluate_quadratic_lanes,
    evaluate_utilities,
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


# The per-robot scalars `advance_robot` carries between calls, in one float array.
ACTIVE = 0  # index of the active behaviour, -1 before the first step
T_ACTIVE = 1  # its behaviour time t_i, s
EXPO = 2  # exp(-|b3| t_i) of the active behaviour, as a running product
CHARGE_STEPS = 3  # charging steps of the current activation (B3.2's delay)
EARNED = 4  # task credit so far, m
COS_H = 5  # cos and sin of the heading the sensors last read with (the next drive step too)
SIN_H = 6
N_SCALARS = 7


@njit(cache=True, nogil=True, error_model="numpy")
def advance_robot(  # type: ignore[no-untyped-def]
    t0,
    n_steps,
    force,
    coef,
    abst,
    decay,
    lanes,
    quadratic,
    plan,
    state_scale,
    state_offset,
    scaled,
    behaviour_ids,
    utility_slots,
    is_task,
    key,
    traj,
    drain,
    charge_at_rest,
    own_motion_credit,
    charger_never_drains,
    carry_task_response,
    dv,
    bp,
    geometry,
    state,
    memory,
    sensors,
    z,
    utilities,
    near,
    table,
    work,
    scalars,
    behaviour_steps,
    avoiding,
    ob_state,
    ob_memory,
    ob_frames,
    ob_keys,
    ob_readings,
    ob_near,
    trace,
    r,
    trace_poses,
    trace_active,
    trace_utilities,
    trace_abstract,
    trace_battery,
    trace_sensors,
):
    """Steps t0 .. t0 + n_steps - 1 of one robot: kernel 2's step, the one the rollout and
    the oracle organiser (`core.evaluation.oracle`) share. The robot is `state` (row 0; row
    1 the own-motion shadow), `memory`, `sensors` (read at step t0) and `scalars`; the
    behaviour is the organiser's choice (arbitration of `coef`, `abst`), or `force` (an
    index into the available behaviours) when force >= 0. With `avoiding` the moving
    obstacles (ob_*) step first and write traj[t + 1]; otherwise traj is only read.
    `behaviour_steps` is the robot's row of executed steps per behaviour.

    Returns (RUNNING or the termination code, the step after the last one taken)."""
    n_sensors = geometry[0].shape[0]
    n_available = behaviour_ids.shape[0]
    n_util = abst.shape[0]
    first_abstract = n_sensors + 1
    dt = dv[0]
    active = int(scalars[ACTIVE])
    t_active = scalars[T_ACTIVE]
    expo = scalars[EXPO]
    charge_steps = int(scalars[CHARGE_STEPS])
    earned = scalars[EARNED]
    cos_h = scalars[COS_H]
    sin_h = scalars[SIN_H]
    # The arena unpacked once, outside the step loop: sensing then counts no references.
    (
        n_rays,
        sensor_range,
        body_radius,
        reach,
        segments,
        circles,
        cell_size,
        nx,
        ny,
        seg_start,
        seg_items,
        circle_start,
        circle_items,
        bounds,
    ) = arena(geometry)
    n_movers = traj.shape[1]
    code = RUNNING
    t_end = t0 + n_steps
    for t in range(t0, t0 + n_steps):
        if avoiding:
            obstacles_step(
                ob_state,
                ob_memory,
                ob_frames,
                ob_keys,
                dv,
                bp,
                geometry,
                ob_readings,
                ob_near,
                True,
                state[0, s.X],
                state[0, s.Y],
                traj,
                t + 1,
            )
        # State variables: sensors, battery, abstract variables (eq. 9) of the active one.
        # The trace records the raw sensors and battery; the polynomial sees them scaled.
        if force >= 0:
            best = force
        elif scaled:
            for j in range(n_sensors + 1):
                raw = sensors[j] if j < n_sensors else state[0, s.BATTERY]
                z[j] = raw * state_scale[j] + state_offset[j]
        else:
            for j in range(n_sensors):
                z[j] = sensors[j]
            z[n_sensors] = state[0, s.BATTERY]
        if force < 0:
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
        behaviour_steps[active] += 1
        t_active += dt
        slot_now = utility_slots[active]
        if slot_now >= 0:
            expo *= decay[slot_now]

        hit = sense_arena(
            state[0, s.X],
            state[0, s.Y],
            cos_h,
            sin_h,
            n_sensors,
            n_rays,
            sensor_range,
            body_radius,
            reach,
            segments,
            circles,
            cell_size,
            nx,
            ny,
            seg_start,
            seg_items,
            circle_start,
            circle_items,
            bounds,
            traj,
            t + 1,
            n_movers,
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
            code = (
                COLLIDED_MOVING_OBSTACLE
                if hit == HIT_MOVING_OBSTACLE
                else COLLIDED_WALL_OR_OBSTACLE
            )
        elif state[0, s.BATTERY] <= EMPTY_BATTERY:
            code = BATTERY_DEPLETED
        if code != RUNNING:
            t_end = t + 1
            break
    scalars[ACTIVE] = active
    scalars[T_ACTIVE] = t_active
    scalars[EXPO] = expo
    scalars[CHARGE_STEPS] = charge_steps
    scalars[EARNED] = earned
    scalars[COS_H] = cos_h
    scalars[SIN_H] = sin_h
    return code, t_end
