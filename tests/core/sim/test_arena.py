"""Arenas as data: validation of user-supplied arenas and the built-in default."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from core.sim.arena import Arena, Circle, Obstacle, default_arena
from core.sim.env import KheperaVectorEnv
from core.sim.robot import KheperaParams
from core.sim.world import World

BODY_RADIUS = KheperaParams().body_radius_m
BOX = Obstacle(polygon=((0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)))
PILLAR = Obstacle(circle=Circle(center=(0.5, 0.5), radius=0.1))


def _arena(starts, obstacles=(), moving=()):
    return Arena(
        width_m=1.0,
        height_m=1.0,
        obstacles=obstacles,
        robot_starts=starts,
        moving_obstacle_starts=moving,
    )


@pytest.mark.parametrize(
    ("start", "obstacle"),
    [
        ((0.31, 0.5, 0.0), BOX),  # just inside the box's edge
        ((0.29, 0.5, 0.0), BOX),  # outside, but overlapping it
        ((0.5, 0.5, 0.0), PILLAR),  # at the pillar's centre
        ((0.58, 0.5, 0.0), PILLAR),  # inside the pillar near its rim
        ((0.62, 0.5, 0.0), PILLAR),  # outside, overlapping
    ],
)
def test_arena_rejects_start_inside_obstacle(start, obstacle):
    with pytest.raises(ValidationError, match="robot_starts"):
        _arena((start,), (obstacle,))


def test_arena_rejects_moving_obstacle_start_inside_obstacle():
    with pytest.raises(ValidationError, match="moving_obstacle_starts"):
        _arena(((0.1, 0.1, 0.0),), (PILLAR,), moving=((0.55, 0.5, 0.0),))


def test_arena_rejects_start_touching_a_wall():
    with pytest.raises(ValidationError, match="clearance"):
        _arena(((0.02, 0.5, 0.0),))


def test_arena_rejects_start_deep_inside_polygon():
    with pytest.raises(ValidationError):
        _arena(((0.5, 0.5, 0.0),), (BOX,))


def test_arena_rejects_start_outside_the_walls():
    with pytest.raises(ValidationError):
        _arena(((1.5, 0.5, 0.0),))


def test_arena_rejects_obstacle_outside():
    with pytest.raises(ValidationError, match="outside the arena"):
        _arena(((0.1, 0.1, 0.0),), (Obstacle(circle=Circle(center=(1.2, 0.5), radius=0.05)),))


def test_obstacle_needs_exactly_one_shape():
    with pytest.raises(ValidationError, match="exactly one"):
        Obstacle()
    with pytest.raises(ValidationError, match="exactly one"):
        Obstacle(polygon=BOX.polygon, circle=PILLAR.circle)


def _inside_polygon(x: float, y: float, polygon) -> bool:
    inside = False
    n = len(polygon)
    for k in range(n):
        (ax, ay), (bx, by) = polygon[k], polygon[(k + 1) % n]
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return inside


def test_default_arena_loads():
    arena = default_arena()
    assert arena.name == "default"
    assert (arena.width_m, arena.height_m) == (1.0, 1.0)
    assert len(arena.obstacles) == 6
    assert len(arena.robot_starts) == 8 and len(arena.moving_obstacle_starts) == 4
    # Every start pose is free: inside the walls, outside every obstacle, with clearance.
    for x, y, _ in arena.robot_starts + arena.moving_obstacle_starts:
        assert 0.03 <= x <= 0.97 and 0.03 <= y <= 0.97
        for obstacle in arena.obstacles:
            if obstacle.polygon is not None:
                assert not _inside_polygon(x, y, obstacle.polygon)
            else:
                (cx, cy), r = obstacle.circle.center, obstacle.circle.radius
                assert math.hypot(x - cx, y - cy) - r >= 0.03
    # A world and env build on it, and no copy starts in contact or terminated.
    world = World.build()
    assert world.arena.arena == arena
    env = KheperaVectorEnv(world, 2, 8, 10, 30.0)
    obs = env.reset(0)
    assert obs.sensors.shape == (16, 8) and not obs.terminated.any()
    np.testing.assert_allclose(obs.poses[:8, 2], np.radians([p[2] for p in arena.robot_starts]))
    obs = env.step(np.zeros((16, 2)))
    assert not obs.terminated.any()


def test_env_refuses_more_copies_than_start_poses():
    with pytest.raises(ValueError, match="copies=9"):
        KheperaVectorEnv(World.build(), 1, 9, 10, 30.0)


@pytest.mark.parametrize(
    ("robot_start", "moving"),
    [
        ((0.1, 0.1, 0.0), ((0.5, 0.5, 0.0), (0.52, 0.5, 0.0))),
        ((0.5, 0.5, 0.0), ((0.53, 0.5, 0.0),)),
    ],
    ids=["two-moving-overlap", "robot-on-moving"],
)
def test_arena_rejects_overlapping_start_poses(robot_start, moving):
    with pytest.raises(ValidationError):
        _arena((robot_start,), moving=moving)
