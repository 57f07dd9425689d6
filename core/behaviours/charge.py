"""B3.1 exponential and B3.2 delayed linear charging: the robot stands still (solar cells)."""

from __future__ import annotations

import numpy as np
from numba import njit

from core.behaviours import params as p


@njit(cache=True, error_model="numpy")
def exponential_charge(energy: float, dt_s: float, bp: np.ndarray) -> float:
    """B3.1: E(t + dt) = E(t) (1 + c_e dt), capped at a full battery."""
    return min(1.0, energy * (1.0 + bp[p.CHARGE_EXPONENTIAL_RATE] * dt_s))


@njit(cache=True, error_model="numpy")
def delayed_linear_charge(energy: float, t_s: float, dt_s: float, bp: np.ndarray) -> float:
    """B3.2: nothing for the first CHARGE_DELAY_STEPS steps, then E(t + dt) = E(t) + c_d dt."""
    if t_s < (bp[p.CHARGE_DELAY_STEPS] - 0.5) * dt_s:
        return energy
    return min(1.0, energy + bp[p.CHARGE_LINEAR_RATE] * dt_s)
