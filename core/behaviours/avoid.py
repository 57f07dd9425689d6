"""B2.1 rotate away and stop, B2.2 rotate away and recede, B2.3 grazing.

Sensor indices follow the Khepera layout: 0-2 look left to front-left, 3-5 front-right to
right, 6-7 to the rear. These are the only behaviours that read the sensors.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from core.behaviours import memory as m
from core.behaviours import params as p
from core.rng import uniform


@njit(cache=True, inline="always", error_model="numpy")
def _left_right(sensors: np.ndarray) -> tuple[float, float]:
    left = max(sensors[0], max(sensors[1], sensors[2]))
    right = max(sensors[3], max(sensors[4], sensors[5]))
    return left, right


@njit(cache=True, error_model="numpy")
def rotate_away_stop(sensors: np.ndarray, bp: np.ndarray) -> tuple[float, float]:
    """B2.1: turn in place away from the more excited side; stop once the front is clear."""
    left, right = _left_right(sensors)
    if max(left, right) < bp[p.AVOID_THRESHOLD]:
        return 0.0, 0.0
    speed = bp[p.TURN_SPEED]
    if left >= right:  # obstacle on the left: turn clockwise
        return speed, -speed
    return -speed, speed


@njit(cache=True, error_model="numpy")
def rotate_away_recede(sensors: np.ndarray, bp: np.ndarray) -> tuple[float, float]:
    """B2.2: as B2.1, but full speed back from an obstacle ahead, full speed on from one behind."""
    front = max(sensors[2], sensors[3])
    rear = max(sensors[6], sensors[7])
    if front >= bp[p.RECEDE_THRESHOLD]:
        return -1.0, -1.0
    if rear >= bp[p.RECEDE_THRESHOLD]:
        return 1.0, 1.0
    return rotate_away_stop(sensors, bp)


@njit(cache=True, error_model="numpy")
def grazing(
    sensors: np.ndarray, mem: np.ndarray, key: np.uint64, bp: np.ndarray
) -> tuple[float, float]:
    """B2.3: a slow, slightly curved forward path whose curvature is re-drawn at random
    moments; near an obstacle it mainly rotates away, giving a forward wiggle. Reads only the
    six front sensors, so the moving obstacles (which have no rear sensors) can run it."""
    draw = uniform(key, int(mem[m.DRAWS]))
    mem[m.DRAWS] += 1.0
    change = bp[p.GRAZING_BIAS_CHANGE_PROBABILITY]
    if draw < change:
        # draw / change is itself uniform on [0, 1): reuse it for the new bias
        mem[m.GRAZING_BIAS] = bp[p.GRAZING_BIAS_MAX] * (2.0 * draw / change - 1.0)
    left, right = _left_right(sensors)
    if max(left, right) >= bp[p.GRAZING_THRESHOLD]:
        forward = bp[p.GRAZING_FORWARD]
        turn = bp[p.GRAZING_TURN]
        if left >= right:
            return forward + turn, forward - turn
        return forward - turn, forward + turn
    bias = mem[m.GRAZING_BIAS]
    return bp[p.GRAZING_SPEED] - bias, bp[p.GRAZING_SPEED] + bias
