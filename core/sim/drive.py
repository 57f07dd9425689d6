"""Differential drive: PI speed controllers, DC motors and body dynamics, eqs. (1)-(5).

The controller samples once per step (eq. 5) and holds its voltages for the step; with the
voltages held, eqs. (1)-(3) are linear first-order ODEs in v and phi-dot, solved exactly, so
the 20 ms step needs no sub-stepping to stay stable; the pose follows the arc of the step-mean
speeds (derivation and accuracy in docs/MODEL.md).

The speed and integral states evolve linearly in themselves and in the wheel references, so
`advance_speeds` can also drive a shadow state (a robot's own-motion credit, docs/MODEL.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.sim import robot as r
from core.sim import state as s

# A robot is at rest through a step when neither wheel's rim moves faster than this at any
# instant of the step (docs/MODEL.md, "Second-edition model": 0.1 mm of travel per 20 ms).
REST_RIM_SPEED_M_S = 0.005
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always", error_model="numpy")
def wheel_speeds(speed: float, turn_rate: float, half_base: float, wheel_radius: float):  # type: ignore[no-untyped-def]
    """Angular speeds (rad/s) of the left and right wheels for body speeds v and phi-dot."""
    left = (speed - turn_rate * half_base) / wheel_radius
    right = (speed + turn_rate * half_base) / wheel_radius
    return left, right


@njit(cache=True, inline="always", error_model="numpy")
def advance_speeds(  # type: ignore[no-untyped-def]
    state: np.ndarray, i: int, ref_left: float, ref_right: float, dv: np.ndarray
):
    """Eqs. (1)-(5) over one step for row i's speeds and integral states (not its pose);
    return the step-mean curvilinear speed (m/s) and turn rate (rad/s)."""
    dt = dv[r.DRIVE_DT]
    ref_left = min(1.0, max(-1.0, ref_left)) * dv[r.DRIVE_REF_SCALE]
    ref_right = min(1.0, max(-1.0, ref_right)) * dv[r.DRIVE_REF_SCALE]

    speed = state[i, s.SPEED]
    turn_rate = state[i, s.TURN_RATE]
    omega_left, omega_right = wheel_speeds(
        speed, turn_rate, dv[r.DRIVE_HALF_WHEEL_BASE], dv[r.DRIVE_WHEEL_RADIUS]
    )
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
    return mean_speed, mean_turn


@njit(cache=True, inline="always", error_model="numpy")
def wrap_angle(angle: float) -> float:
    """(angle + pi) % 2 pi - pi, bit for bit, without the library call where angle + pi lies
    in [0, 2 pi) already (almost every step): there the remainder is exactly angle + pi."""
    shifted = angle + math.pi
    if not (0.0 <= shifted < TWO_PI):
        shifted = shifted % TWO_PI
    return shifted - math.pi


@njit(cache=True, inline="always", error_model="numpy")
def drive_step_at(
    state: np.ndarray,
    i: int,
    ref_left: float,
    ref_right: float,
    dv: np.ndarray,
    cos_heading: float,
    sin_heading: float,
) -> float:
    """`drive_step` for a caller that already holds cos and sin of robot i's heading (the
    sensor step computed them): the same result, one sine and cosine fewer."""
    dt = dv[r.DRIVE_DT]
    mean_speed, mean_turn = advance_speeds(state, i, ref_left, ref_right, dv)
    heading = state[i, s.HEADING]
    dtheta = mean_turn * dt
    if abs(dtheta) < 1e-9:
        state[i, s.X] += mean_speed * dt * cos_heading
        state[i, s.Y] += mean_speed * dt * sin_heading
    else:
        radius = mean_speed / mean_turn
        state[i, s.X] += radius * (math.sin(heading + dtheta) - sin_heading)
        state[i, s.Y] -= radius * (math.cos(heading + dtheta) - cos_heading)
    state[i, s.HEADING] = wrap_angle(heading + dtheta)
    return mean_speed


@njit(cache=True, inline="always", error_model="numpy")
def drive_step(
    state: np.ndarray, i: int, ref_left: float, ref_right: float, dv: np.ndarray
) -> float:
    """Advance robot i by one step toward normalised wheel references; return the step-mean
    curvilinear speed (m/s, negative backwards): the step's path length is |it| dt."""
    heading = state[i, s.HEADING]
    return drive_step_at(state, i, ref_left, ref_right, dv, math.cos(heading), math.sin(heading))


@njit(cache=True, inline="always", error_model="numpy")
def at_rest_through_step(  # type: ignore[no-untyped-def]
    speed_before: float, turn_before: float, speed_after: float, turn_after: float, dv
) -> bool:
    """Whether no wheel rim moved faster than REST_RIM_SPEED_M_S at any instant of the step.

    Within a step v and phi-dot are exponentials (monotone), so each one's largest magnitude
    is at an end of the step, and a wheel's rim speed |v +- phi-dot L/2| is at most
    max|v| + max|phi-dot| L/2.
    """
    speed = max(abs(speed_before), abs(speed_after))
    turn = max(abs(turn_before), abs(turn_after))
    return speed + turn * dv[r.DRIVE_HALF_WHEEL_BASE] <= REST_RIM_SPEED_M_S
