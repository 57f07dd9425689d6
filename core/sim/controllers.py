"""A hand-written wander-and-avoid controller for driving the bare simulator (benchmarks,
tests, examples): cruise ahead; turn in place away from what the four forward sensors see;
drive on, briskly, away from what the side and rear sensors see (moving obstacles do not
see the robots, so the way to survive one coming from the side or behind is to leave)."""

from __future__ import annotations

import numpy as np
from numba import njit

THRESHOLD = 0.01  # the defaults of `wander_and_avoid`
FLEE_SPEED = 0.4
TURN_SPEED = 0.3


def wander_and_avoid(
    sensors: np.ndarray,
    cruise: np.ndarray,
    out: np.ndarray,
    threshold: float = THRESHOLD,
    flee_speed: float = FLEE_SPEED,
    turn_speed: float = TURN_SPEED,
) -> np.ndarray:
    """Write (left, right) references into out (n, 2) from readings (n, 8); cruise (n,).

    A Python wrapper that passes every argument: numba's dispatch of a call that leaves
    defaults out costs about 80 microseconds, more than the kernel for 500 robots."""
    _wander_and_avoid(sensors, cruise, out, threshold, flee_speed, turn_speed)
    return out


@njit(cache=True, error_model="numpy")
def _wander_and_avoid(  # type: ignore[no-untyped-def]
    sensors, cruise, out, threshold, flee_speed, turn_speed
):
    for i in range(sensors.shape[0]):
        front_left = max(sensors[i, 1], sensors[i, 2])
        front_right = max(sensors[i, 3], sensors[i, 4])
        side = max(sensors[i, 0], sensors[i, 5])
        rear = max(sensors[i, 6], sensors[i, 7])
        turn = 0.0
        forward = cruise[i]
        if max(front_left, front_right) > threshold:
            turn = -turn_speed if front_left >= front_right else turn_speed
            forward = -0.1
        elif side > threshold or rear > threshold:
            forward = flee_speed
            turn = -0.1 if sensors[i, 0] >= sensors[i, 5] else 0.1
        out[i, 0] = forward - turn
        out[i, 1] = forward + turn
