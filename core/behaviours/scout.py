"""B4.1 rotational scouting and B4.2 seeking scouting."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.behaviours import params as p


@njit(cache=True, error_model="numpy")
def rotational_scout(bp: np.ndarray) -> tuple[float, float]:
    """B4.1: pure clockwise rotation in place (left wheel forward, right wheel back)."""
    return bp[p.SCOUT_SPEED], -bp[p.SCOUT_SPEED]


@njit(cache=True, error_model="numpy")
def seeking_scout(t_s: float, bp: np.ndarray) -> tuple[float, float]:
    """B4.2: {w1, w2} = {sin(c_s1 t), -cos(c_s2 t)}, t the behaviour time (paper Sect. IV-d)."""
    return math.sin(bp[p.SEEK_C1] * t_s), -math.cos(bp[p.SEEK_C2] * t_s)
