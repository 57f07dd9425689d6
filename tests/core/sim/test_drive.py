"""Differential drive, eqs. (1)-(5): speed tracking, step response, straight runs, rotation."""

import math

import numpy as np
import pytest

from core.sim import state as s
from core.sim.drive import drive_step, drive_step_at, wrap_angle
from core.sim.robot import KheperaParams
from tests.core.sim.helpers import DT_S, drive_constant, empty_arena, single_robot_env

PARAMS = KheperaParams()
HALF_BASE_M = PARAMS.wheel_base_m / 2.0
V_TOP = PARAMS.top_speed_m_s


def rim_speeds_from_poses(poses: np.ndarray) -> np.ndarray:
    """Per-step mean rim speeds (left, right) in m/s, for straight runs or in-place turns.

    Straight along the heading: v = displacement / dt. In place: the heading change gives
    phi-dot, and each rim moves at -/+ phi-dot * half the wheel base.
    """
    dx = np.diff(poses[:, 0])
    dy = np.diff(poses[:, 1])
    heading = poses[:-1, 2]
    v = (dx * np.cos(heading) + dy * np.sin(heading)) / DT_S
    turn = np.diff(np.unwrap(poses[:, 2])) / DT_S
    return np.column_stack([v - turn * HALF_BASE_M, v + turn * HALF_BASE_M])


@pytest.mark.parametrize(
    ("left", "right"), [(0.3, 0.3), (1.0, 1.0), (-0.5, -0.5), (0.4, -0.4), (-0.7, 0.7)]
)
def test_steady_state_wheel_speed_equals_reference(left, right):
    # 3 m x 3 m so that even full speed for 1.2 s stays clear of the walls.
    env = single_robot_env(empty_arena(1.5, 1.5, side_m=3.0), steps=60)
    poses = drive_constant(env, left, right, 60)
    rims = rim_speeds_from_poses(poses)
    want = np.array([left, right]) * V_TOP
    # After 1 s (50 steps) the PI loop has settled.
    np.testing.assert_allclose(rims[50:], np.tile(want, (10, 1)), rtol=1e-6, atol=0.0)


def _crossing_time_s(t: np.ndarray, y: np.ndarray, level: float) -> float:
    k = int(np.argmax(y >= level))
    assert k > 0 and y[k] >= level, "the response never reaches the level"
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


@pytest.mark.parametrize(("left", "right"), [(0.5, 0.5), (-0.5, 0.5)])
def test_step_response_rises_in_about_100_ms_without_sustained_oscillation(left, right):
    env = single_robot_env(empty_arena(0.5, 1.5, side_m=3.0), steps=100)
    poses = drive_constant(env, left, right, 100)
    target = right * V_TOP
    y = rim_speeds_from_poses(poses)[:, 1] / target  # right wheel, normalised to 1
    # A per-step mean speed is the speed at the step's midpoint to second order.
    t = (np.arange(len(y)) + 0.5) * DT_S
    rise_s = _crossing_time_s(t, y, 0.9) - _crossing_time_s(t, y, 0.1)
    assert 0.040 <= rise_s <= 0.200, f"10-90% rise time {rise_s * 1000:.1f} ms"
    assert y.max() - 1.0 < 0.10, f"overshoot {100 * (y.max() - 1):.1f}%"
    last = y[-int(0.5 / DT_S) :]
    assert np.max(np.abs(last - 1.0)) < 1e-6, "still oscillating in the last 0.5 s"


@pytest.mark.parametrize(("reference", "duration_s"), [(0.3, 2.0), (1.0, 1.0), (0.1, 4.0)])
def test_straight_run_distance(reference, duration_s):
    steps = round(duration_s / DT_S)
    env = single_robot_env(empty_arena(0.2, 1.5, side_m=3.0), steps=steps)
    start = env.reset(0).poses[0]
    travelled = 0.0
    for _ in range(steps):
        obs = env.step(np.array([[reference, reference]]))
        travelled += obs.distance_m[0]
    end = obs.poses[0]
    distance = math.hypot(end[0] - start[0], end[1] - start[1])
    v = reference * V_TOP
    # From rest the speed lags the reference by about one rise time (~100 ms).
    assert v * (duration_s - 0.2) <= distance <= v * duration_s
    assert travelled == pytest.approx(distance, rel=1e-12)  # the reported path length
    assert abs(end[1] - start[1]) < 1e-12  # heading 0: no lateral drift
    assert abs(end[2]) < 1e-12


@pytest.mark.parametrize(("left", "right"), [(0.3, -0.3), (-1.0, 1.0)])
def test_pure_rotation_turns_in_place(left, right):
    env = single_robot_env(empty_arena(0.5, 0.5, heading_deg=30.0), steps=100)
    poses = drive_constant(env, left, right, 100)
    assert np.max(np.abs(poses[:, :2] - [0.5, 0.5])) < 1e-9
    turned = np.unwrap(poses[:, 2])[-1] - poses[0, 2]
    # Right wheel forward turns counter-clockwise (heading up); about 2 s at v_r / half base.
    expected = 2.0 * (right * V_TOP) / PARAMS.wheel_base_m * 2.0
    assert math.copysign(1.0, turned) == math.copysign(1.0, right)
    assert abs(turned) == pytest.approx(abs(expected), rel=0.1)


def _fine_integration(refs: list[tuple[float, float]], dt_s: float, substeps: int) -> np.ndarray:
    """Eqs. (1)-(5) integrated by RK4 with the controller sampled once per step.

    Returns (steps, 5): v, phi-dot, x, y, heading after each step, from rest at (0.5, 0.5, 0).
    """
    p = PARAMS
    mass, inertia = p.mass_kg, p.mass_kg * p.body_radius_m**2 / 2.0  # uniform disc
    a_scale = 1.0 / p.wheel_radius_m  # wheel torque -> body force
    b_scale = HALF_BASE_M / p.wheel_radius_m  # wheel torque -> body torque
    km, ka, res = p.motor_torque_constant_n_m_a, p.motor_back_emf_a_s, p.motor_resistance_ohm
    radius = p.wheel_radius_m
    v = turn = int_l = int_r = 0.0
    x, y, heading = 0.5, 0.5, 0.0
    out = []
    for ref_l, ref_r in refs:
        r_l, r_r = ref_l * V_TOP / radius, ref_r * V_TOP / radius
        w_l, w_r = (v - turn * HALF_BASE_M) / radius, (v + turn * HALF_BASE_M) / radius
        u_l = p.controller_kp * w_l + p.controller_ki * int_l  # eq. (4)
        u_r = p.controller_kp * w_r + p.controller_ki * int_r
        int_l += (w_l - r_l) * dt_s  # eq. (5)
        int_r += (w_r - r_r) * dt_s

        def f(q, u_l=u_l, u_r=u_r):
            v_, turn_, _, _, heading_ = q
            wl = (v_ - turn_ * HALF_BASE_M) / radius
            wr = (v_ + turn_ * HALF_BASE_M) / radius
            tau_l = km * (u_l / res - wl * ka)  # eq. (3)
            tau_r = km * (u_r / res - wr * ka)
            return np.array(
                [
                    (a_scale * (tau_l + tau_r) - p.linear_friction_n_s_m * v_) / mass,  # (1)
                    (b_scale * (tau_r - tau_l) - p.angular_friction_n_m_s * turn_) / inertia,
                    v_ * math.cos(heading_),
                    v_ * math.sin(heading_),
                    turn_,
                ]
            )

        q = np.array([v, turn, x, y, heading])
        h = dt_s / substeps
        for _ in range(substeps):
            k1 = f(q)
            k2 = f(q + h / 2 * k1)
            k3 = f(q + h / 2 * k2)
            k4 = f(q + h * k3)
            q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        v, turn, x, y, heading = q
        out.append(q)
    return np.array(out)


def test_drive_matches_fine_integration_of_eqs_1_to_5():
    refs = [(0.4, 0.2)] * 25 + [(-0.3, 0.5)] * 25
    want = _fine_integration(refs, DT_S, substeps=100)
    env = single_robot_env(empty_arena(0.5, 0.5), steps=len(refs))
    env.reset(0)
    got = []
    for ref in refs:
        env.step(np.array([ref]))
        got.append(env.state[0, [s.SPEED, s.TURN_RATE, s.X, s.Y, s.HEADING]].copy())
    got = np.array(got)
    # The speeds solve eqs. (1)-(3) exactly under held voltages.
    np.testing.assert_allclose(got[:, 0], want[:, 0], rtol=0, atol=1e-9 * np.abs(want[:, 0]).max())
    np.testing.assert_allclose(got[:, 1], want[:, 1], rtol=0, atol=1e-9 * np.abs(want[:, 1]).max())
    heading_error = (got[:, 4] - want[:, 4] + math.pi) % (2 * math.pi) - math.pi
    assert np.max(np.abs(heading_error)) < 1e-9
    # The pose follows a constant-curvature arc per step at the step-mean speeds: exact for
    # path length and heading, off by a fraction of a millimetre after sharp transients.
    assert np.max(np.hypot(got[:, 2] - want[:, 2], got[:, 3] - want[:, 3])) < 5e-4


def test_heading_wrap_equals_the_modulo_expression_bit_for_bit():
    # wrap_angle skips the library remainder where angle + pi is already in [0, 2 pi); it
    # must give what (angle + pi) % (2 pi) - pi gives, at the edges of the range too.
    rng = np.random.default_rng(3)
    edges = [-math.pi, math.pi, -math.pi - 1e-16, math.pi - 1e-16, 0.0, -0.0, 3 * math.pi]
    angles = np.concatenate([rng.uniform(-8.0, 8.0, 5000), rng.uniform(-3.2, 3.2, 5000), edges])
    angles = np.concatenate([angles, np.nextafter(angles, np.inf), np.nextafter(angles, -np.inf)])
    for angle in angles:
        want = (float(angle) + math.pi) % (2.0 * math.pi) - math.pi
        assert np.float64(wrap_angle(float(angle))).tobytes() == np.float64(want).tobytes()


def test_drive_step_at_equals_drive_step_bit_for_bit():
    # The rollout passes the heading's cos and sin its sensors already computed.
    dv = PARAMS.drive_vector(DT_S)
    rng = np.random.default_rng(4)
    a = np.zeros((1, s.N_COLUMNS))
    a[0, s.HEADING] = 3.1
    b = a.copy()
    headings = []
    for left, right in rng.uniform(-1.2, 1.2, size=(3000, 2)):
        heading = b[0, s.HEADING]
        speed_a = drive_step(a, 0, left, right, dv)
        speed_b = drive_step_at(b, 0, left, right, dv, math.cos(heading), math.sin(heading))
        assert speed_a == speed_b
        assert a.tobytes() == b.tobytes()
        headings.append(a[0, s.HEADING])
    assert np.abs(np.diff(headings)).max() > math.pi  # the heading wrapped around
    assert abs(a[0, s.X]) > 0.0
