"""Battery, eq. (7), and collisions: when a robot's evaluation ends, and why."""

import math

import numpy as np
import pytest

from core.sim.arena import Arena, Circle, Obstacle
from core.sim.env import (
    BATTERY_DEPLETED,
    COLLIDED_MOVING_OBSTACLE,
    COLLIDED_WALL_OR_OBSTACLE,
    TERMINATION_NAMES,
    KheperaVectorEnv,
)
from core.sim.robot import KheperaParams
from core.sim.world import World
from tests.core.sim.helpers import empty_arena, single_robot_env

BODY_RADIUS = KheperaParams().body_radius_m
STILL = np.zeros((1, 2))


@pytest.mark.parametrize(
    ("battery_life_s", "dt_s"), [(10.0, 0.02), (7.0, 0.02), (1.0, 0.01), (40.0, 0.02)]
)
def test_battery_empty_exactly_at_battery_life(battery_life_s, dt_s):
    expected_step = round(battery_life_s / dt_s)
    env = single_robot_env(
        empty_arena(), steps=expected_step + 5, battery_life_s=battery_life_s, dt_s=dt_s
    )
    env.reset(0)
    for t in range(1, expected_step):
        obs = env.step(STILL)
        assert not obs.terminated[0], f"terminated at step {t}, before {expected_step}"
        # Eq. (7): E(t) = 1 - t dt / T_B while not charging.
        assert obs.battery[0] == pytest.approx(1.0 - t * dt_s / battery_life_s, abs=1e-12)
    obs = env.step(STILL)
    assert obs.terminated[0]
    assert obs.termination_step[0] == expected_step
    assert obs.reason[0] == BATTERY_DEPLETED
    assert TERMINATION_NAMES[int(obs.reason[0])] == "battery"
    assert obs.battery[0] == pytest.approx(0.0, abs=1e-9)


def test_charging_robot_does_not_drain():
    env = single_robot_env(empty_arena(), steps=300, battery_life_s=2.0)
    env.reset(0)
    for _ in range(50):  # drain to half
        obs = env.step(STILL)
    half = obs.battery[0]
    assert half == pytest.approx(0.5, abs=1e-12)
    charging = np.array([True])
    for _ in range(100):  # would have emptied the battery twice over
        obs = env.step(STILL, charging=charging)
        assert obs.battery[0] == half
        assert not obs.terminated[0]
    # With a gain, the battery rises by it each step and stops at full.
    obs = env.step(STILL, charging=charging, battery_gain=np.array([0.1]))
    assert obs.battery[0] == pytest.approx(half + 0.1, abs=1e-12)
    for _ in range(10):
        obs = env.step(STILL, charging=charging, battery_gain=np.array([0.1]))
    assert obs.battery[0] == 1.0


def test_collision_detected_at_contact_not_before():
    # Creep toward the right wall (x = 1) at 2 cm/s, 0.4 mm per step.
    steps = 400
    env = single_robot_env(empty_arena(0.9, 0.5, 0.0), steps=steps)
    env.reset(0)
    refs = np.array([[0.02, 0.02]])
    for t in range(1, steps + 1):
        obs = env.step(refs)
        gap = 1.0 - obs.poses[0, 0]
        if gap < BODY_RADIUS:
            break
        assert not obs.terminated[0], f"step {t}: terminated with {gap - BODY_RADIUS:.2e} m left"
    else:
        pytest.fail("the robot never reached the wall")
    assert obs.terminated[0] and obs.termination_step[0] == t
    assert obs.reason[0] == COLLIDED_WALL_OR_OBSTACLE
    assert TERMINATION_NAMES[int(obs.reason[0])] == "collision"
    assert BODY_RADIUS - gap < 0.0005  # caught within one step's travel of contact
    # A terminated robot stays put whatever it is told.
    after = env.step(np.array([[1.0, 1.0]]))
    np.testing.assert_array_equal(after.poses, obs.poses)
    assert after.distance_m[0] == 0.0 and after.termination_step[0] == t


def test_collision_with_a_stationary_circle_at_contact():
    pillar = Obstacle(circle=Circle(center=(0.7, 0.5), radius=0.05))
    env = single_robot_env(empty_arena(0.5, 0.5, 0.0, obstacles=(pillar,)), steps=600)
    env.reset(0)
    refs = np.array([[0.02, 0.02]])
    for t in range(1, 601):
        obs = env.step(refs)
        gap = math.hypot(obs.poses[0, 0] - 0.7, obs.poses[0, 1] - 0.5) - 0.05
        if gap < BODY_RADIUS:
            break
        assert not obs.terminated[0], f"step {t}: terminated with {gap - BODY_RADIUS:.2e} m left"
    else:
        pytest.fail("the robot never reached the pillar")
    assert obs.terminated[0] and obs.termination_step[0] == t
    assert obs.reason[0] == COLLIDED_WALL_OR_OBSTACLE


def test_collision_with_moving_obstacle_at_two_radii():
    # A moving obstacle starts 15 cm ahead, facing the robot, which creeps toward it; the
    # arena is large enough that nothing else is in reach.
    arena = empty_arena(0.5, 0.5, 0.0, moving_obstacle_starts=((0.65, 0.5, 180.0),))
    env = KheperaVectorEnv(World.build(arena=arena), 1, 1, 1000, 1.0e6)
    env.reset(3)
    refs = np.array([[0.05, 0.05]])
    for t in range(1, 1001):
        obs = env.step(refs)
        mover = env.moving_obstacle_poses(0, t)[0]
        centres = math.hypot(obs.poses[0, 0] - mover[0], obs.poses[0, 1] - mover[1])
        if centres < 2 * BODY_RADIUS:
            break
        assert not obs.terminated[0], f"step {t}: terminated {centres:.4f} m apart"
    else:
        pytest.fail("the robot never met the moving obstacle")
    assert obs.terminated[0] and obs.termination_step[0] == t
    assert obs.reason[0] == COLLIDED_MOVING_OBSTACLE
    assert TERMINATION_NAMES[int(obs.reason[0])] == "collision_moving"


def test_terminated_robot_does_not_stop_the_others():
    # Two copies: one creeps into the wall, the other keeps driving.
    arena = Arena(width_m=1.0, height_m=1.0, robot_starts=((0.96, 0.5, 0.0), (0.5, 0.5, 180.0)))
    env = KheperaVectorEnv(World.build(arena=arena), 1, 2, 200, 1.0e6)
    env.reset(0)
    for _ in range(100):
        obs = env.step(np.array([[0.1, 0.1], [0.1, 0.1]]))
    assert obs.terminated.tolist() == [True, False]
    assert obs.distance_m[1] > 0.0
