"""A hand-written wander-and-avoid controller for driving the bare simulator (benchmarks,
tests, examples): cruise ahead, turn away from what the front sensors see, flee from what
the rear sensors see."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def wander_and_avoid(
    sensors: np.ndarray, cruise: np.ndarray, out: np.ndarray, threshold: float = 0.02
) -> np.ndarray:
    """Write (left, right) references into out (n, 2) from readings (n, 8); cruise (n,)."""
    for i in range(sensors.shape[0]):
        s = sensors[i]
        left = max(s[0], max(s[1], s[2]))
        right = max(s[3], max(s[4], s[5]))
        rear = max(s[6], s[7])
        turn = 0.0
        if max(left, right) > threshold:
            turn = -0.3 if left >= right else 0.3
        forward = cruise[i]
        if rear > threshold:
            forward = 0.5
        elif turn != 0.0:
            forward = -0.1
        out[i, 0] = forward - turn
        out[i, 1] = forward + turn
    return out
