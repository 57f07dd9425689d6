"""The oracle organiser's compiled loop (`_oracle_rollout`) and its order of plans (`better`);
`core.evaluation.oracle` is its interface and docs/MODEL.md sect. 13 its rule. Its steps are
`core.evaluation.advance2.advance_robot`'s, sensing with `sense_arena` inlined."""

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
from core.sim.env import BATTERY_DEPLETED, RUNNING
from core.sim.obstacles import obstacles_reset
from core.sim.sensors import scratch_size
from core.sim.sensors2 import N_WORK_ROWS, ray_table, sense_v2

#: At most this many steps bring a robot to rest from any speed it can reach (17 from full
#: speed, docs/MODEL.md "Charging only at rest"): the stop-to-charge check's bound.
STOP_STEPS = 64
#: Task credit below this (m) counts as none (ties among behaviours that make no progress).
NO_PROGRESS_M = 1e-12


@njit(cache=True, inline="always", error_model="numpy")
def better(  # type: ignore[no-untyped-def]
    credit, first, follow, battery, have, best_credit, best_first, best_follow, best_battery
):
    """Whether a viable plan beats the best so far (none if not `have`): more task credit
    over the horizon; on a tie (within NO_PROGRESS_M), more of it in the first segment
    (progress now, not later: else "wait a step, then go" ties with "go"); then, if neither
    earns anything, how far the task behaviour gets after it; then the fuller battery."""
    if not have or credit > best_credit + NO_PROGRESS_M:
        return True
    if credit < best_credit - NO_PROGRESS_M:
        return False
    if first > best_first + NO_PROGRESS_M:
        return True
    if first < best_first - NO_PROGRESS_M:
        return False
    if follow != best_follow:
        return follow > best_follow
    return battery > best_battery


@njit(cache=True, nogil=True, error_model="numpy")
def _oracle_rollout(  # type: ignore[no-untyped-def]
    coef,
    abst,
    decay,
    lanes,
    plan,
    state_scale,
    state_offset,
    z,
    utilities,
    behaviour_ids,
    utility_slots,
    is_task,
    charger,
    copies,
    starts,
    keys,
    trajectories,
    steps,
    drain,
    charge_at_rest,
    own_motion_credit,
    charger_never_drains,
    carry_task_response,
    dv,
    bp,
    geometry,
    horizon,
    every,
    force,
    charge_below,
    avoiding,
    moving_starts,
    moving_keys,
    fitness,
    reason,
    termination_step,
    behaviour_steps,
    decisions,
    simulated,
):
    n_sensors = geometry[0].shape[0]
    n_available = behaviour_ids.shape[0]
    n_moving = moving_keys.shape[0]
    traj = trajectories[0]
    # The robot (real) and its look-ahead copy (look): drive state, memory, sensors, scalars.
    state = np.zeros((2, s.N_COLUMNS))
    memory = np.zeros(mem_cols.N_COLUMNS)
    sensors = np.zeros(n_sensors)
    scalars = np.zeros(N_SCALARS)
    look_state = np.zeros((2, s.N_COLUMNS))
    look_memory = np.zeros(mem_cols.N_COLUMNS)
    look_sensors = np.zeros(n_sensors)
    look_scalars = np.zeros(N_SCALARS)
    look_steps = np.zeros(n_available, dtype=np.int64)
    ob_state = np.zeros((n_moving, s.N_COLUMNS))
    ob_memory = np.zeros((n_moving, mem_cols.N_COLUMNS))
    ob_frames = np.zeros((1, n_moving + 1, 2))
    look_ob_state = np.zeros((n_moving, s.N_COLUMNS))
    look_ob_memory = np.zeros((n_moving, mem_cols.N_COLUMNS))
    look_ob_frames = np.zeros((1, n_moving + 1, 2))
    ob_readings = np.zeros(n_sensors)
    ob_near = np.empty(scratch_size(geometry, n_moving + 1), dtype=np.int64)
    near = np.empty(scratch_size(geometry, n_moving + 1), dtype=np.int64)
    table = ray_table(geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    no_trace = np.zeros((1, 1, 3))
    no_trace_i = np.zeros((1, 1), dtype=np.int64)
    no_trace_2 = np.zeros((1, 1))
    # Pre: the robot after a sequence's first segment; look: after the whole sequence.
    pre_state = np.zeros((2, s.N_COLUMNS))
    pre_memory = np.zeros(mem_cols.N_COLUMNS)
    pre_sensors = np.zeros(n_sensors)
    pre_scalars = np.zeros(N_SCALARS)
    pre_ob_state = np.zeros((n_moving, s.N_COLUMNS))
    pre_ob_memory = np.zeros((n_moving, mem_cols.N_COLUMNS))
    pre_ob_frames = np.zeros((1, n_moving + 1, 2))
    # Per first behaviour a, its best sequence: viable, task credit, battery at the end,
    # steps survived (when none is viable), and whether one failed only on the battery.
    viable = np.zeros(n_available, dtype=np.bool_)
    credit = np.zeros(n_available)
    end_battery = np.zeros(n_available)
    survived = np.zeros(n_available, dtype=np.int64)
    battery_failed = np.zeros(n_available, dtype=np.bool_)
    follow_up = np.zeros(n_available)
    first_credit = np.zeros(n_available)
    task = -1
    for a in range(n_available):
        if is_task[a] and task < 0:
            task = a
    switches = np.zeros(5, dtype=np.int64)

    def hold(b, key, t0, n, xs, xm, xz, xc, xos, xom, xof):  # type: ignore[no-untyped-def]
        return advance_robot(
            t0, n, b, coef, abst, decay, lanes, False, plan, state_scale, state_offset, False,
            behaviour_ids, utility_slots, is_task, key, traj, drain, charge_at_rest,
            own_motion_credit, charger_never_drains, carry_task_response, dv, bp, geometry,
            xs, xm, xz, z, utilities, near, table, work,
            xc, look_steps, avoiding, xos, xom, xof, moving_keys, ob_readings, ob_near, False,
            0, no_trace, no_trace_i, no_trace, no_trace, no_trace_2, no_trace,
        )  # fmt: skip

    for r in range(copies):
        key = keys[r]
        state[:, :] = 0.0
        state[0, s.X] = starts[r, 0]
        state[0, s.Y] = starts[r, 1]
        state[0, s.HEADING] = starts[r, 2]
        state[0, s.BATTERY] = 1.0
        memory[:] = 0.0
        if avoiding:
            obstacles_reset(moving_starts, ob_state, ob_memory, ob_frames, traj)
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
        scalars[ACTIVE] = -1.0
        scalars[T_ACTIVE] = 0.0
        scalars[EXPO] = 1.0
        scalars[CHARGE_STEPS] = 0.0
        scalars[EARNED] = 0.0
        scalars[COS_H] = cos_h
        scalars[SIN_H] = sin_h
        for a in range(n_available):
            behaviour_steps[r, a] = 0
        reason[r] = RUNNING
        termination_step[r] = -1
        decisions[r] = 0
        simulated[r] = 0
        charging_mode = False
        t = 0
        while t < steps:
            choice = force
            if force < 0:
                decisions[r] += 1
                h = min(horizon, steps - t)
                # Switch times of the sequences "a for d steps, then b to the horizon".
                n_switch = 0
                for q in range(5):
                    d = min(every, h) if q == 0 else (h * q) // 4
                    if n_switch == 0 or d > switches[n_switch - 1]:
                        switches[n_switch] = d
                        n_switch += 1
                found_credit = False
                for a in range(n_available):
                    viable[a] = False
                    credit[a] = -1.0
                    first_credit[a] = -1.0
                    follow_up[a] = -1.0
                    end_battery[a] = -1.0
                    survived[a] = 0
                    battery_failed[a] = False
                    pre_state[:, :] = state
                    pre_memory[:] = memory
                    pre_sensors[:] = sensors
                    pre_scalars[:] = scalars
                    if avoiding:
                        pre_ob_state[:, :] = ob_state
                        pre_ob_memory[:, :] = ob_memory
                        pre_ob_frames[:, :, :] = ob_frames
                    q = 0
                    for j in range(1, h + 1):
                        # The first segment, a held, one step further.
                        code, _ = hold(a, key, t + j - 1, 1, pre_state, pre_memory, pre_sensors,
                                       pre_scalars, pre_ob_state, pre_ob_memory,
                                       pre_ob_frames)  # fmt: skip
                        simulated[r] += 1
                        if code != RUNNING:
                            survived[a] = max(survived[a], j)
                            battery_failed[a] = battery_failed[a] or code == BATTERY_DEPLETED
                            break
                        at_switch = q < n_switch and j == switches[q]
                        if at_switch:
                            q += 1
                        elif not is_task[a] or charger < 0 or j < switches[0]:
                            continue  # (a plan is executed for `every` steps at least)
                        # Then b to the horizon (at a switch time; b = a only at the horizon),
                        # or (a task behaviour, at every step) stop at once.
                        first = pre_scalars[EARNED] - scalars[EARNED]
                        for b in range(n_available):
                            if at_switch:
                                if (b == a) != (j == h):
                                    continue
                            elif b != charger:
                                continue
                            look_state[:, :] = pre_state
                            look_memory[:] = pre_memory
                            look_sensors[:] = pre_sensors
                            look_scalars[:] = pre_scalars
                            if avoiding:
                                look_ob_state[:, :] = pre_ob_state
                                look_ob_memory[:, :] = pre_ob_memory
                                look_ob_frames[:, :, :] = pre_ob_frames
                            t_end = t + j
                            k = t_end
                            code = RUNNING
                            if at_switch and j < h:
                                code, t_end = hold(b, key, t + j, h - j, look_state,
                                                   look_memory, look_sensors, look_scalars,
                                                   look_ob_state, look_ob_memory,
                                                   look_ob_frames)  # fmt: skip
                                simulated[r] += t_end - t - j
                            if code == RUNNING and charger >= 0:
                                # The plan must end where the robot can still stop: holding
                                # the charger it comes to rest (or the episode ends) without a
                                # collision and on its battery. Without this, "wait one step,
                                # then go" always hides the wall beyond the horizon.
                                rest = (
                                    look_scalars[CHARGE_STEPS] > 0
                                    and int(look_scalars[ACTIVE]) == charger
                                )
                                k = t_end
                                while not rest and k < steps and k < t_end + STOP_STEPS:
                                    code, k = hold(charger, key, k, 1, look_state, look_memory,
                                                   look_sensors, look_scalars, look_ob_state,
                                                   look_ob_memory, look_ob_frames)  # fmt: skip
                                    simulated[r] += 1
                                    if code != RUNNING:
                                        break
                                    rest = look_scalars[CHARGE_STEPS] > 0
                                if code == RUNNING and not rest and k < steps:
                                    code = BATTERY_DEPLETED  # cannot stop: as good as empty
                            if code != RUNNING:
                                survived[a] = max(survived[a], t_end - t)
                                battery_failed[a] = battery_failed[a] or code == BATTERY_DEPLETED
                                continue
                            gain = look_scalars[EARNED] - scalars[EARNED]
                            battery_end = look_state[0, s.BATTERY]
                            follow = 0.0
                            if gain > NO_PROGRESS_M:
                                found_credit = True
                            elif not found_credit and task >= 0:
                                # No credit: how far the task behaviour would get from here
                                # (until it hits something) breaks the tie.
                                before = look_scalars[EARNED]
                                t_from = min(k, steps)
                                code, t_after = hold(task, key, t_from, min(h, steps - t_from),
                                                     look_state, look_memory, look_sensors,
                                                     look_scalars, look_ob_state,
                                                     look_ob_memory, look_ob_frames)  # fmt: skip
                                simulated[r] += t_after - t_from
                                follow = look_scalars[EARNED] - before
                            if better(gain, first, follow, battery_end, viable[a], credit[a],
                                      first_credit[a], follow_up[a], end_battery[a]):  # fmt: skip
                                viable[a] = True
                                credit[a] = gain
                                first_credit[a] = first
                                follow_up[a] = follow
                                end_battery[a] = battery_end
                battery = state[0, s.BATTERY]
                remaining = (steps - t) * drain + STOP_STEPS * drain
                if charging_mode and (battery >= 1.0 or battery >= remaining):
                    charging_mode = False
                if charger >= 0 and not charging_mode:
                    blocked = False
                    for a in range(n_available):
                        blocked = blocked or (is_task[a] and battery_failed[a] and not viable[a])
                    charging_mode = blocked or (battery < charge_below and battery < remaining)
                choice = -1
                if charging_mode and viable[charger]:
                    choice = charger
                else:
                    # By the plans' order (`better`), ties to the earlier listed.
                    for a in range(n_available):
                        if viable[a] and (
                            choice < 0
                            or better(credit[a], first_credit[a], follow_up[a], end_battery[a],
                                      True, credit[choice], first_credit[choice],
                                      follow_up[choice], end_battery[choice])
                        ):  # fmt: skip
                            choice = a
                if choice < 0:
                    # Nothing is viable: the one that survives longest (a later decision may
                    # find a way out), then the earlier listed.
                    choice = 0
                    for a in range(1, n_available):
                        if survived[a] > survived[choice]:
                            choice = a
            n = min(every, steps - t)
            code, t_end = advance_robot(
                t, n, choice, coef, abst, decay, lanes, False, plan, state_scale,
                state_offset, False, behaviour_ids, utility_slots, is_task, key, traj, drain,
                charge_at_rest, own_motion_credit, charger_never_drains, carry_task_response,
                dv, bp, geometry, state, memory, sensors,
                z, utilities, near, table, work, scalars, behaviour_steps[r], avoiding,
                ob_state, ob_memory, ob_frames, moving_keys, ob_readings, ob_near, False, 0,
                no_trace, no_trace_i, no_trace, no_trace, no_trace_2, no_trace,
            )  # fmt: skip
            if code != RUNNING:
                reason[r] = code
                termination_step[r] = t_end
                break
            t = t_end
        fitness[r] = scalars[EARNED]
