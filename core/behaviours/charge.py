"""B3.1 exponential and B3.2 delayed linear charging: the robot stands still (solar cells).

Both command the wheels to 0. Which steps charge is the rollout's choice
(`evaluation.charging`): every step of the behaviour (first edition) or only the steps at
which the robot is at rest (docs/MODEL.md, "Second-edition model").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from core.behaviours import params as p


@njit(cache=True, error_model="numpy")
def exponential_charge(energy: float, dt_s: float, bp: np.ndarray) -> float:
    """B3.1: E(t + dt) = E(t) (1 + c_e dt), capped at a full battery."""
    return min(1.0, energy * (1.0 + bp[p.CHARGE_EXPONENTIAL_RATE] * dt_s))


@njit(cache=True, error_model="numpy")
def delayed_linear_charge(energy: float, steps_before: int, dt_s: float, bp: np.ndarray) -> float:
    """B3.2: nothing on the first CHARGE_DELAY_STEPS charging steps of an activation, then
    E(t + dt) = E(t) + c_d dt; steps_before counts the activation's charging steps so far."""
    if steps_before < bp[p.CHARGE_DELAY_STEPS]:
        return energy
    return min(1.0, energy + bp[p.CHARGE_LINEAR_RATE] * dt_s)
