"""Kernel 2 (`evaluation.kernel: 2`, the default): kernel 1's rollout with less work per step.

The same model, robot by robot, step by step, as `core.evaluation.rollout.rollout` (kernel 1,
kept unchanged so that experiments stored before kernel 2 replay exactly). It differs in
three places, each of which may change results in the last bits:

- sensing is `core.sim.sensors2.sense_v2` (in the step loop `sense_arena`, inlined): the
  robot's 40 rays are the SIMD lanes of branch-free loops, one near object at a time
  (kernel 1: sensor by sensor, with branches);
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
from core.evaluation.advance2 import (
    ACTIVE,
    CHARGE_STEPS,
    COS_H,
    EARNED,
    EXPO,
    N_SCALARS,
    SIN_H,
    T_ACTIVE,
    advance_robot,
)
from core.sim import state as s
from core.sim.env import (
    RUNNING,
)
from core.sim.obstacles import obstacles_reset
from core.sim.sensors import scratch_size
from core.sim.sensors2 import N_WORK_ROWS, ray_table, sense_v2
from core.um.utility import (
    LANES,
    quadratic_lanes,
    utility_plan,
)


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
    # moving obstacles that see the robot (`evaluation.obstacles_avoid: robots`): then
    # trajectories[env] is each robot's own, written as it goes, from these starts and keys
    avoiding,
    moving_starts,
    moving_keys,
    trace_movers,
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
    scalars = np.zeros(N_SCALARS)
    n_moving = moving_keys.shape[0]
    ob_state = np.zeros((n_moving, s.N_COLUMNS))
    ob_memory = np.zeros((n_moving, mem_cols.N_COLUMNS))
    ob_frames = np.zeros((1, n_moving + 1, 2))
    ob_readings = np.zeros(n_sensors)
    ob_near = np.empty(scratch_size(geometry, n_moving + 1), dtype=np.int64)

    for r in range(n_robots):
        b = r // copies
        c = r % copies
        coef = coefficients[b]
        if quadratic:
            quadratic_lanes(coef, lanes)
        abst = abstract[b]
        for u in range(n_util):
            decay[u] = math.exp(-abs(abst[u, 2]) * dt)
        traj = trajectories[env_index[b]]
        if avoiding:
            obstacles_reset(moving_starts, ob_state, ob_memory, ob_frames, traj)
        key = keys[r]
        state[0, :] = 0.0
        state[0, s.X] = starts[c, 0]
        state[0, s.Y] = starts[c, 1]
        state[0, s.HEADING] = starts[c, 2]
        state[0, s.BATTERY] = 1.0
        state[1, :] = 0.0  # the shadow of the task behaviours' own response starts at rest
        memory[:] = 0.0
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

        scalars[ACTIVE] = -1.0
        scalars[T_ACTIVE] = 0.0
        scalars[EXPO] = 1.0
        scalars[CHARGE_STEPS] = 0.0
        scalars[EARNED] = 0.0
        scalars[COS_H] = cos_h
        scalars[SIN_H] = sin_h
        code, t_end = advance_robot(
            0,
            steps,
            -1,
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
            behaviour_steps[r],
            avoiding,
            ob_state,
            ob_memory,
            ob_frames,
            moving_keys,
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
        )
        reason[r] = code
        if code != RUNNING:
            termination_step[r] = t_end
        if trace and avoiding:
            trace_movers[r, :, :, :] = traj
        fitness[r] = scalars[EARNED]
