"""Packed behaviour constants for the default Khepera, and sensor vectors by side."""

from __future__ import annotations

import numpy as np

from core.behaviours import memory as m
from core.behaviours.params import BehaviourParams
from core.sim.robot import KheperaParams

ROBOT = KheperaParams()
DT_S = 0.02


def packed(**overrides: float) -> np.ndarray:
    return BehaviourParams(**overrides).pack(ROBOT.top_speed_m_s, ROBOT.wheel_base_m)


def readings(**by_index: float) -> np.ndarray:
    """Eight sensor readings, zero except the given ones: readings(s2=0.4)."""
    out = np.zeros(8)
    for name, value in by_index.items():
        out[int(name[1:])] = value
    return out


def fresh_memory() -> np.ndarray:
    return np.zeros(m.N_COLUMNS)
