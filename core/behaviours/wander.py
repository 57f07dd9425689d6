"""B1.1 straight-line wandering and B1.2 drunkard's walk (the task behaviours)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.behaviours import memory as m
from core.behaviours import params as p
from core.rng import uniform


@njit(cache=True, error_model="numpy")
def straight_wander(bp: np.ndarray) -> tuple[float, float]:
    """B1.1: both motors at the wander speed."""
    return bp[p.WANDER_SPEED], bp[p.WANDER_SPEED]


@njit(cache=True, error_model="numpy")
def drunkards_walk(
    t_s: float, dt_s: float, mem: np.ndarray, key: np.uint64, bp: np.ndarray
) -> tuple[float, float]:
    """B1.2: straight runs of random duration, each followed by an in-place turn to a random
    new heading (angle uniform on [-pi, pi), timed at the nominal turn rate).

    The phases are timed by a clock: the behaviour time t_s (per activation: each activation
    begins a new run), or the time spent in B1.2 over all activations (cumulative: an
    interrupted run or turn resumes where it stopped). Call once per step B1.2 is active.
    """
    if bp[p.DRUNKARD_CUMULATIVE] != 0.0:
        clock = mem[m.WALK_CLOCK_S]
        mem[m.WALK_CLOCK_S] = clock + dt_s
    else:
        clock = t_s
    if clock == 0.0:  # first step (of the activation, or of all B1.2 time): begin with a run
        mem[m.TURN_DIRECTION] = 0.0
        mem[m.PHASE_END_S] = _run_duration(mem, key, bp)
    elif clock >= mem[m.PHASE_END_S]:
        if mem[m.TURN_DIRECTION] == 0.0:
            angle = (2.0 * _draw(mem, key) - 1.0) * math.pi
            mem[m.TURN_DIRECTION] = 1.0 if angle >= 0.0 else -1.0
            mem[m.PHASE_END_S] = clock + abs(angle) / bp[p.NOMINAL_TURN_RATE]
        else:
            mem[m.TURN_DIRECTION] = 0.0
            mem[m.PHASE_END_S] = clock + _run_duration(mem, key, bp)
    direction = mem[m.TURN_DIRECTION]
    if direction == 0.0:
        return bp[p.WANDER_SPEED], bp[p.WANDER_SPEED]
    # direction +1: counter-clockwise (left wheel back, right wheel forward)
    return -direction * bp[p.TURN_SPEED], direction * bp[p.TURN_SPEED]


@njit(cache=True, inline="always", error_model="numpy")
def _draw(mem: np.ndarray, key: np.uint64) -> float:
    value = uniform(key, int(mem[m.DRAWS]))
    mem[m.DRAWS] += 1.0
    return value


@njit(cache=True, inline="always", error_model="numpy")
def _run_duration(mem: np.ndarray, key: np.uint64, bp: np.ndarray) -> float:
    return bp[p.RUN_MIN_S] + (bp[p.RUN_MAX_S] - bp[p.RUN_MIN_S]) * _draw(mem, key)
