"""Differential drive: PI speed controllers, DC motors and body dynamics, eqs. (1)-(5).

The controller samples once per step (eq. 5) and holds its voltages for the step; with the
voltages held, eqs. (1)-(3) are linear first-order ODEs in v and phi-dot, solved exactly, so
the 20 ms step needs no sub-stepping to stay stable; the pose follows the arc of the step-mean
speeds (derivation and accuracy in docs/MODEL.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.sim import robot as r
from core.sim import state as s


@njit(cache=True, inline="always", error_model="numpy")
def wheel_speeds(speed: float, turn_rate: float, half_base: float, wheel_radius: float):  # type: ignore[no-untyped-def]
    """Angular speeds (rad/s) of the left and right wheels for body speeds v and phi-dot."""
    left = (speed - turn_rate * half_base) / wheel_radius
    right = (speed + turn_rate * half_base) / wheel_radius
    return left, right


@njit(cache=True, error_model="numpy")
def drive_step(
    state: np.ndarray, i: int, ref_left: float, ref_right: float, dv: np.ndarray
) -> float:
    """Advance robot i by one step toward normalised wheel references; return path length (m)."""
    dt = dv[r.DRIVE_DT]
    half_base = dv[r.DRIVE_HALF_WHEEL_BASE]
    wheel_radius = dv[r.DRIVE_WHEEL_RADIUS]
    ref_left = min(1.0, max(-1.0, ref_left)) * dv[r.DRIVE_REF_SCALE]
    ref_right = min(1.0, max(-1.0, ref_right)) * dv[r.DRIVE_REF_SCALE]

    speed = state[i, s.SPEED]
    turn_rate = state[i, s.TURN_RATE]
    omega_left, omega_right = wheel_speeds(speed, turn_rate, half_base, wheel_radius)
    # Eq. (4) with the integral states at time t, then eq. (5).
    u_left = dv[r.DRIVE_KP] * omega_left + dv[r.DRIVE_KI] * state[i, s.INTEGRAL_LEFT]
    u_right = dv[r.DRIVE_KP] * omega_right + dv[r.DRIVE_KI] * state[i, s.INTEGRAL_RIGHT]
    state[i, s.INTEGRAL_LEFT] += (omega_left - ref_left) * dt
    state[i, s.INTEGRAL_RIGHT] += (omega_right - ref_right) * dt

    speed_ss = dv[r.DRIVE_GAIN_V] * (u_left + u_right)
    turn_ss = dv[r.DRIVE_GAIN_W] * (u_right - u_left)
    mean_speed = speed_ss + (speed - speed_ss) * dv[r.DRIVE_MEAN_V]
    mean_turn = turn_ss + (turn_rate - turn_ss) * dv[r.DRIVE_MEAN_W]
    state[i, s.SPEED] = speed_ss + (speed - speed_ss) * dv[r.DRIVE_DECAY_V]
    state[i, s.TURN_RATE] = turn_ss + (turn_rate - turn_ss) * dv[r.DRIVE_DECAY_W]

    heading = state[i, s.HEADING]
    dtheta = mean_turn * dt
    if abs(dtheta) < 1e-9:
        state[i, s.X] += mean_speed * dt * math.cos(heading)
        state[i, s.Y] += mean_speed * dt * math.sin(heading)
    else:
        radius = mean_speed / mean_turn
        state[i, s.X] += radius * (math.sin(heading + dtheta) - math.sin(heading))
        state[i, s.Y] -= radius * (math.cos(heading + dtheta) - math.cos(heading))
    state[i, s.HEADING] = (heading + dtheta + math.pi) % (2.0 * math.pi) - math.pi
    return abs(mean_speed) * dt
