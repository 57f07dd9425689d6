"""The compiled steps of `core.sim.env.KheperaVectorEnv`: sensing, one step and whole
wander-and-avoid episodes of every robot, with kernel 1's or kernel 2's sensing; and the
termination codes they store per robot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.sim import state as s
from core.sim.controllers import FLEE_SPEED, THRESHOLD, TURN_SPEED, _wander_and_avoid
from core.sim.drive import at_rest_through_step, drive_step_at
from core.sim.sensors import HIT_MOVING_OBSTACLE, HIT_NOTHING, scratch_size, sense
from core.sim.sensors2 import arena, sense_arena

# Termination reasons, as stored per robot.
RUNNING = 0
COLLIDED_WALL_OR_OBSTACLE = 1
COLLIDED_MOVING_OBSTACLE = 2
BATTERY_DEPLETED = 3
TERMINATION_NAMES = {
    RUNNING: "running",
    COLLIDED_WALL_OR_OBSTACLE: "collision",
    COLLIDED_MOVING_OBSTACLE: "collision_moving",
    BATTERY_DEPLETED: "battery",
}
EMPTY_BATTERY = 1e-9  # below this the battery counts as depleted (absorbs rounding)


@njit(cache=True, inline="always", error_model="numpy")
def _heading_trig(trig, i, heading):  # type: ignore[no-untyped-def]
    """cos and sin of robot i's heading: trig[i] = (heading, cos, sin) as last computed,
    reused when the heading is that one (the sensing's pair serves the next drive step:
    the same libm results), else computed and kept (a heading set from outside included;
    -0.0 is not 0.0 here, since sin keeps the sign)."""
    kept = trig[i, 0]
    if kept != heading or math.copysign(1.0, kept) != math.copysign(1.0, heading):
        trig[i, 0] = heading
        trig[i, 1] = math.cos(heading)
        trig[i, 2] = math.sin(heading)
    return trig[i, 1], trig[i, 2]


@njit(cache=True, error_model="numpy")
def _sense_only(  # type: ignore[no-untyped-def]
    state,
    t,
    copies,
    trajectories,
    env_index,
    geometry,
    kernel,
    table,
    work,
    sensors,
    trig,
):
    near = np.empty(scratch_size(geometry, trajectories.shape[2]), dtype=np.int64)
    n_sensors = geometry[0].shape[0]
    readings = np.zeros(n_sensors)
    n_frames = trajectories.shape[0] * trajectories.shape[1]
    frames = trajectories.reshape((n_frames, trajectories.shape[2], trajectories.shape[3]))
    # kernel 2 reads the arena unpacked here, once: its sensing then counts no references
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
    for i in range(state.shape[0]):
        cos_h, sin_h = _heading_trig(trig, i, state[i, s.HEADING])
        frame = env_index[i // copies] * trajectories.shape[1] + t
        if kernel == 2:
            sense_arena(
                state[i, s.X],
                state[i, s.Y],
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
                frames,
                frame,
                frames.shape[1],
                readings,
                near,
                table,
                work,
            )
        else:
            sense(
                state[i, s.X],
                state[i, s.Y],
                cos_h,
                sin_h,
                n_sensors,
                geometry,
                frames,
                frame,
                frames.shape[1],
                -1,
                readings,
                near,
            )
        for j in range(n_sensors):
            sensors[i, j] = readings[j]  # no sensors[i] view: it costs two atomic NRT calls


@njit(cache=True, error_model="numpy")
def _step_all(  # type: ignore[no-untyped-def]
    state,
    refs,
    charging,
    gain,
    drain,
    charge_at_rest,
    charger_never_drains,
    t,
    copies,
    trajectories,
    env_index,
    dv,
    geometry,
    kernel,
    table,
    work,
    sensors,
    trig,
    reason,
    termination_step,
    distance,
    at_rest,
):
    near = np.empty(scratch_size(geometry, trajectories.shape[2]), dtype=np.int64)
    n_sensors = geometry[0].shape[0]
    readings = np.zeros(n_sensors)
    n_frames = trajectories.shape[0] * trajectories.shape[1]
    frames = trajectories.reshape((n_frames, trajectories.shape[2], trajectories.shape[3]))
    # kernel 2 reads the arena unpacked here, once: its sensing then counts no references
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
    for i in range(state.shape[0]):
        distance[i] = 0.0
        at_rest[i] = True  # a terminated robot stays put
        if reason[i] != RUNNING:
            continue
        speed_before = state[i, s.SPEED]
        turn_before = state[i, s.TURN_RATE]
        cos_h, sin_h = _heading_trig(trig, i, state[i, s.HEADING])
        mean_speed = drive_step_at(state, i, refs[i, 0], refs[i, 1], dv, cos_h, sin_h)
        distance[i] = abs(mean_speed) * dv[0]
        at_rest[i] = at_rest_through_step(
            speed_before, turn_before, state[i, s.SPEED], state[i, s.TURN_RATE], dv
        )
        if charging[i] and (at_rest[i] or not charge_at_rest):
            state[i, s.BATTERY] = min(1.0, max(0.0, state[i, s.BATTERY] + gain[i]))
        elif not (charging[i] and charger_never_drains):
            state[i, s.BATTERY] = max(0.0, state[i, s.BATTERY] - drain)
    # Then every robot still running senses (a second loop; same results).
    for i in range(state.shape[0]):
        if reason[i] != RUNNING:
            continue
        cos_h, sin_h = _heading_trig(trig, i, state[i, s.HEADING])
        frame = env_index[i // copies] * trajectories.shape[1] + t
        if kernel == 2:
            hit = sense_arena(
                state[i, s.X],
                state[i, s.Y],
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
                frames,
                frame,
                frames.shape[1],
                readings,
                near,
                table,
                work,
            )
        else:
            hit = sense(
                state[i, s.X],
                state[i, s.Y],
                cos_h,
                sin_h,
                n_sensors,
                geometry,
                frames,
                frame,
                frames.shape[1],
                -1,
                readings,
                near,
            )
        for j in range(n_sensors):
            sensors[i, j] = readings[j]  # no sensors[i] view: it costs two atomic NRT calls
        if hit != HIT_NOTHING:
            reason[i] = (
                COLLIDED_MOVING_OBSTACLE
                if hit == HIT_MOVING_OBSTACLE
                else COLLIDED_WALL_OR_OBSTACLE
            )
            termination_step[i] = t
        elif state[i, s.BATTERY] <= EMPTY_BATTERY:
            reason[i] = BATTERY_DEPLETED
            termination_step[i] = t


@njit(cache=True, error_model="numpy")
def _run_wander_and_avoid(  # type: ignore[no-untyped-def]
    steps,
    t_start,
    cruise,
    refs,
    state,
    charging,
    gain,
    drain,
    charge_at_rest,
    charger_never_drains,
    copies,
    trajectories,
    env_index,
    dv,
    geometry,
    kernel,
    table,
    work,
    sensors,
    trig,
    reason,
    termination_step,
    distance,
    at_rest,
):
    executed = 0
    for k in range(steps):
        for i in range(reason.shape[0]):
            executed += reason[i] == RUNNING
        _wander_and_avoid(sensors, cruise, refs, THRESHOLD, FLEE_SPEED, TURN_SPEED)
        _step_all(
            state,
            refs,
            charging,
            gain,
            drain,
            charge_at_rest,
            charger_never_drains,
            t_start + k + 1,
            copies,
            trajectories,
            env_index,
            dv,
            geometry,
            kernel,
            table,
            work,
            sensors,
            trig,
            reason,
            termination_step,
            distance,
            at_rest,
        )
    return executed
