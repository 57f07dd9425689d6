"""Moving obstacles: Khepera-like robots with front sensors only, driven by grazing (B2.3).

They see walls, stationary obstacles and each other, but not the evaluated robots, so their
whole trajectory is a function of the environment seed alone: it is computed once per seed
and shared by every individual evaluated with that seed (common random numbers). With
`evaluation.obstacles_avoid: robots` they see the evaluated robot too: then each robot has
obstacles of its own, stepped with it by the rollout through `obstacles_step`, the one step
both cases share.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.behaviours import memory as mem_cols
from core.behaviours.avoid import grazing
from core.rng import STREAM_ENVIRONMENT, stream_keys
from core.sim import state as s
from core.sim.drive import drive_step_at
from core.sim.sensors import HIT_NOTHING, scratch_size, sense
from core.sim.world import N_FRONT_SENSORS, World


def moving_obstacle_trajectory(
    world: World, env_seed: int, steps: int, n_moving: int
) -> np.ndarray:
    """Poses (steps + 1, n_moving, 3) of the moving obstacles for one environment seed."""
    starts = world.arena.moving_starts[:n_moving]
    keys = stream_keys(env_seed, STREAM_ENVIRONMENT, len(starts))
    out = np.empty((steps + 1, len(starts), 3))
    if len(starts):
        _trajectory(
            starts,
            keys,
            steps,
            world.drive,
            world.behaviour,
            world.geometry,
            out,
        )
    return out


@njit(cache=True, error_model="numpy")
def _trajectory(  # type: ignore[no-untyped-def]
    starts,
    keys,
    steps,
    dv,
    bp,
    geometry,
    out,
):
    n = starts.shape[0]
    state = np.zeros((n, s.N_COLUMNS))
    memory = np.zeros((n, mem_cols.N_COLUMNS))
    frames = np.empty((1, n + 1, 2))  # the last row: an evaluated robot, if they see it
    readings = np.zeros(geometry[0].shape[0])
    near = np.empty(scratch_size(geometry, n + 1), dtype=np.int64)
    obstacles_reset(starts, state, memory, frames, out)
    for t in range(steps):
        obstacles_step(
            state,
            memory,
            frames,
            keys,
            dv,
            bp,
            geometry,
            readings,
            near,
            False,
            0.0,
            0.0,
            out,
            t + 1,
        )


@njit(cache=True, error_model="numpy")
def obstacles_reset(starts, state, memory, frames, out):  # type: ignore[no-untyped-def]
    """Moving obstacles at their start poses, at rest: `state` and `memory` rows, the
    positions in `frames[0]` and the poses in `out[0]`."""
    state[:, :] = 0.0
    memory[:, :] = 0.0
    for i in range(starts.shape[0]):
        state[i, s.X] = starts[i, 0]
        state[i, s.Y] = starts[i, 1]
        state[i, s.HEADING] = starts[i, 2]
        frames[0, i, 0] = starts[i, 0]
        frames[0, i, 1] = starts[i, 1]
        out[0, i, 0] = starts[i, 0]
        out[0, i, 1] = starts[i, 1]
        out[0, i, 2] = starts[i, 2]


@njit(cache=True, error_model="numpy")
def obstacles_step(  # type: ignore[no-untyped-def]
    state,
    memory,
    frames,
    keys,
    dv,
    bp,
    geometry,
    readings,
    near,
    see_robot,
    robot_x,
    robot_y,
    out,
    frame,
):
    """One step of every moving obstacle (n = len(keys)), one after the other, each reading
    the others where they are now; their poses go to out[frame].

    frames is (1, n + 1, 2): the obstacles' positions, and in the last row the evaluated
    robot's. With see_robot their front sensors also see the robot at (robot_x, robot_y)
    (`evaluation.obstacles_avoid: robots`), so grazing turns them away from it as from
    anything else; the robot never stops them (touching it is the robot's collision)."""
    n = keys.shape[0]
    seen = n
    if see_robot:
        frames[0, n, 0] = robot_x
        frames[0, n, 1] = robot_y
        seen = n + 1
    for i in range(n):
        heading = state[i, s.HEADING]
        c = math.cos(heading)
        sn = math.sin(heading)
        sense(
            state[i, s.X],
            state[i, s.Y],
            c,
            sn,
            N_FRONT_SENSORS,
            geometry,
            frames,
            0,
            seen,
            i,
            readings,
            near,
        )
        left, right = grazing(readings, memory[i], keys[i], bp)
        x_before = state[i, s.X]
        y_before = state[i, s.Y]
        drive_step_at(state, i, left, right, dv, c, sn)
        # Contact only: no sensor reads, so the heading's cosine and sine go unused.
        hit = sense(
            state[i, s.X],
            state[i, s.Y],
            1.0,
            0.0,
            0,
            geometry,
            frames,
            0,
            n,
            i,
            readings,
            near,
        )
        if hit != HIT_NOTHING:
            # A moving obstacle never passes through anything: it stays put, may still turn.
            state[i, s.X] = x_before
            state[i, s.Y] = y_before
            state[i, s.SPEED] = 0.0
        frames[0, i, 0] = state[i, s.X]
        frames[0, i, 1] = state[i, s.Y]
        out[frame, i, 0] = state[i, s.X]
        out[frame, i, 1] = state[i, s.Y]
        out[frame, i, 2] = state[i, s.HEADING]
