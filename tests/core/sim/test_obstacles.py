"""Moving obstacles (grazing Kheperas, Sect. III-B): they never pass through anything."""

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.sim.arena import default_arena
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.robot import KheperaParams
from core.sim.world import World

BODY_RADIUS = KheperaParams().body_radius_m


def _segments_and_circles(arena):
    """The arena's walls and obstacle edges, and its circles, straight from the arena data."""
    w, h = arena.width_m, arena.height_m
    segments = [(0.0, 0.0, w, 0.0), (w, 0.0, w, h), (w, h, 0.0, h), (0.0, h, 0.0, 0.0)]
    circles = []
    for obstacle in arena.obstacles:
        if obstacle.polygon is not None:
            pts = obstacle.polygon
            segments += [(*pts[k], *pts[(k + 1) % len(pts)]) for k in range(len(pts))]
        else:
            circles.append((*obstacle.circle.center, obstacle.circle.radius))
    return np.array(segments), np.array(circles).reshape(-1, 3)


def _distance_to_segment(points: np.ndarray, seg: np.ndarray) -> np.ndarray:
    a, b = seg[:2], seg[2:]
    e = b - a
    t = np.clip(((points - a) @ e) / (e @ e), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * e - points, axis=-1)


def _assert_never_overlapping(traj: np.ndarray) -> float:
    """Check every pose against every wall, obstacle and other mover; return the closest gap."""
    centres = traj[:, :, :2]
    segments, circles = _segments_and_circles(default_arena())
    closest = np.inf
    for seg in segments:
        gap = _distance_to_segment(centres, seg).min() - BODY_RADIUS
        assert gap >= -1e-9
        closest = min(closest, gap)
    for cx, cy, radius in circles:
        gap = (np.hypot(centres[..., 0] - cx, centres[..., 1] - cy) - radius).min() - BODY_RADIUS
        assert gap >= -1e-9
        closest = min(closest, gap)
    n = centres.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            apart = np.linalg.norm(centres[:, i] - centres[:, j], axis=-1)
            gap = apart.min() - 2 * BODY_RADIUS
            assert gap >= -1e-9, f"movers {i} and {j} overlap"
            closest = min(closest, gap)
    # They do wander: each covers a good distance rather than sitting still.
    path = np.linalg.norm(np.diff(centres, axis=0), axis=-1).sum(axis=0)
    assert np.all(path > 5.0), f"path lengths {path}"
    return closest


@pytest.mark.parametrize("seed", [0, 1, 2, 12345])
def test_moving_obstacles_never_cross_wall_or_obstacle_over_long_run(seed):
    world = World.build()
    steps = 20_000
    traj = moving_obstacle_trajectory(world, seed, steps, len(world.arena.moving_starts))
    assert traj.shape == (steps + 1, 4, 3)
    _assert_never_overlapping(traj)
    spread = traj[:, :, :2].max(axis=0) - traj[:, :, :2].min(axis=0)
    assert np.all(spread > 0.3)


def test_blind_moving_obstacles_stop_at_contact():
    # With avoidance disabled they drive into walls and each other; the contact rule alone
    # must keep them out.
    world = World.build(behaviour=BehaviourParams(grazing_threshold=1.0))
    traj = moving_obstacle_trajectory(world, 0, 5000, len(world.arena.moving_starts))
    assert _assert_never_overlapping(traj) < 1e-4  # they did reach contact


def test_moving_obstacle_trajectory_depends_only_on_seed_and_has_a_common_prefix():
    world = World.build()
    short = moving_obstacle_trajectory(world, 5, 200, 4)
    long = moving_obstacle_trajectory(world, 5, 1000, 4)
    np.testing.assert_array_equal(short, long[:201])
    other = moving_obstacle_trajectory(world, 6, 200, 4)
    assert not np.array_equal(short, other)
    np.testing.assert_array_equal(short[0], other[0])  # same pre-specified starts
