"""IR proximity readings, eq. (6), checked against hand computations for flat walls."""

import math

import numpy as np
import pytest

from core.sim.arena import Arena, Circle, Obstacle, _segment_bounds
from core.sim.geometry import point_segment_distance, ray_circle, ray_segment
from core.sim.robot import KHEPERA_IR_POSES_MM_DEG, KheperaParams
from core.sim.sensors import _circle_beyond, _segment_beyond, scratch_size, sense
from core.sim.world import World
from tests.core.sim.helpers import empty_arena, flat_wall_reading, single_robot_env

PARAMS = KheperaParams()
D = PARAMS.sensor_range_m
APERTURE = math.radians(45.0)
RAYS = 5
FRONT = [0, 1, 2, 3, 4, 5]
REAR = [6, 7]


def readings_at(arena: Arena) -> np.ndarray:
    return single_robot_env(arena).reset(0).sensors[0]


# The wall straight ahead, by heading: (arena x, arena y) of the robot for a wall-to-centre
# distance `ahead` in a 1 m arena.
def _facing_wall(ahead: float, heading_deg: float) -> tuple[float, float]:
    return {
        0.0: (1.0 - ahead, 0.5),
        90.0: (0.5, 1.0 - ahead),
        180.0: (ahead, 0.5),
        -90.0: (0.5, ahead),
    }[heading_deg]


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0, -90.0])
@pytest.mark.parametrize("d", [0.006, 0.01, 0.02, 0.035, 0.049])
def test_flat_wall_reading_matches_eq6_by_hand(d, heading_deg):
    # Sensors 2 and 3 sit 25 mm ahead of the centre, looking straight ahead: the wall is at
    # normal incidence, d away. The others see it obliquely or not at all.
    ahead = 0.025 + d
    x, y = _facing_wall(ahead, heading_deg)
    got = readings_at(empty_arena(x, y, heading_deg))
    want = [flat_wall_reading(ahead, pose, APERTURE, RAYS, D) for pose in KHEPERA_IR_POSES_MM_DEG]
    # The normal-incidence value, written out: mean over phi_k of max(0, 1 - d/(D cos phi_k))^2.
    phis = [-APERTURE / 2 + (k + 0.5) * APERTURE / RAYS for k in range(RAYS)]
    normal = sum(max(0.0, 1.0 - d / math.cos(phi) / D) ** 2 for phi in phis) / RAYS
    assert want[2] == pytest.approx(normal, rel=1e-12)
    assert got[2] == pytest.approx(normal, abs=1e-12)
    assert got[3] == pytest.approx(normal, abs=1e-12)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert got[2] > 0.0


def test_readings_rise_as_the_wall_nears():
    values = [readings_at(empty_arena(1.0 - 0.025 - d, 0.5))[2] for d in (0.04, 0.02, 0.01)]
    assert values[0] < values[1] < values[2]


def test_nothing_beyond_range():
    # The wall 1 mm beyond D from the nearest sensors: every ray's d exceeds D.
    assert np.all(readings_at(empty_arena(1.0 - 0.025 - (D + 0.001), 0.5)) == 0.0)
    # Sanity for the set-up: 1 mm inside D the straight-ahead sensors do see it.
    near = readings_at(empty_arena(1.0 - 0.025 - (D - 0.001), 0.5))
    assert near[2] > 0.0 and near[3] > 0.0
    # In the middle of an empty arena nothing is in range at all.
    assert np.all(readings_at(empty_arena(0.5, 0.5)) == 0.0)


def test_rear_sensors_see_behind():
    # A pillar behind the robot: its near surface 15 mm behind the rear sensors (x = -24 mm).
    radius = 0.02
    behind = Obstacle(circle=Circle(center=(0.5 - 0.024 - 0.015 - radius, 0.5), radius=radius))
    got = readings_at(empty_arena(0.5, 0.5, 0.0, obstacles=(behind,)))
    assert np.all(got[REAR] > 0.0)
    assert np.all(got[FRONT] == 0.0)
    assert got[6] == pytest.approx(got[7], abs=1e-12)  # symmetric about the heading


@pytest.mark.parametrize("d", [0.006, 0.02, 0.04])
def test_rear_sensors_read_a_wall_behind_by_eq6(d):
    # Facing away from the left wall: sensors 6 and 7 (x = -24 mm, heading 180) are d from it.
    got = readings_at(empty_arena(0.024 + d, 0.5, 0.0))
    phis = [-APERTURE / 2 + (k + 0.5) * APERTURE / RAYS for k in range(RAYS)]
    want = sum(max(0.0, 1.0 - d / math.cos(phi) / D) ** 2 for phi in phis) / RAYS
    assert got[6] == pytest.approx(want, abs=1e-12)
    assert got[7] == pytest.approx(want, abs=1e-12)
    assert np.all(got[FRONT] == 0.0)


def _polygon_circle(cx: float, cy: float, radius: float, n: int = 32) -> Obstacle:
    angles = 2 * math.pi * np.arange(n) / n
    return Obstacle(
        polygon=tuple((cx + radius * math.cos(a), cy + radius * math.sin(a)) for a in angles)
    )


def test_reading_unaffected_by_many_nearby_segments():
    # A flat box face 15 mm ahead of sensors 2 and 3, plus two 32-gon pillars beside the
    # robot (out of the front sensors' view) that the arena lists first: 64 + 4 segments
    # within reach. The box's reading must be the same with or without the pillars.
    box = Obstacle(polygon=((0.54, 0.45), (0.60, 0.45), (0.60, 0.55), (0.54, 0.55)))
    pillars = (_polygon_circle(0.5, 0.555, 0.02), _polygon_circle(0.5, 0.445, 0.02))
    alone = readings_at(empty_arena(0.5, 0.5, obstacles=(box,)))
    crowded = readings_at(empty_arena(0.5, 0.5, obstacles=(*pillars, box)))
    want = flat_wall_reading(0.04, KHEPERA_IR_POSES_MM_DEG[2], APERTURE, RAYS, D)
    assert alone[2] == pytest.approx(want, abs=1e-12)
    assert crowded[2] == pytest.approx(want, abs=1e-12)


def _random_segments(rng: np.random.Generator, n: int) -> np.ndarray:
    segments = rng.uniform(0.0, 1.0, size=(n, 4))
    segments[: n // 4, 2:] = segments[: n // 4, :2]  # zero-length
    segments[n // 4 : n // 2, 3] = segments[n // 4 : n // 2, 1]  # horizontal, like walls
    return segments


def test_cheap_segment_reject_never_drops_a_segment_within_the_limit():
    # The sensor kernel skips a segment's exact distance when the point is outside its grown
    # bounding box or far from its line; that must only ever skip segments beyond the limit.
    rng = np.random.default_rng(5)
    segments = _random_segments(rng, 400)
    bounds = _segment_bounds(segments)
    points = rng.uniform(-0.1, 1.1, size=(400, 2))
    rejected = 0
    for limit in (0.05, 0.08, 0.3):
        for item, (ax, ay, bx, by) in enumerate(segments):
            for px, py in points[item % 40 :: 40]:
                d = point_segment_distance(px, py, ax, ay, bx, by)
                if _segment_beyond(px, py, bounds, item, limit):
                    assert d > limit, (item, px, py, limit)
                    rejected += 1
    assert rejected > 1000  # the test exercises the reject path


def test_cheap_circle_reject_never_drops_a_circle_within_the_limit():
    rng = np.random.default_rng(6)
    rejected = 0
    for _ in range(5000):
        px, py, cx, cy = rng.uniform(0.0, 1.0, size=4)
        radius, limit = rng.uniform(0.0, 0.1, size=2)
        d = math.hypot(px - cx, py - cy) - radius
        if _circle_beyond(px, py, cx, cy, radius + limit):
            assert d > limit
            rejected += 1
    assert rejected > 1000


def test_readings_with_the_cheap_rejects_equal_the_full_ray_cast():
    # A box turned by 30 degrees (no edge is axis-aligned) and a pillar: the readings along a
    # path past both equal a ray cast against every segment and circle, without grid or rejects.
    box = Obstacle(
        polygon=tuple(
            (
                0.5 + 0.08 * math.cos(math.radians(30 + 90 * k)),
                0.5 + 0.08 * math.sin(math.radians(30 + 90 * k)),
            )
            for k in range(4)
        )
    )
    pillar = Obstacle(circle=Circle(center=(0.3, 0.3), radius=0.04))
    world = World.build(arena=empty_arena(0.2, 0.8, 0.0, obstacles=(box, pillar)))
    geometry = world.geometry
    segments, circles = world.arena.segments, world.arena.circles
    out = np.zeros(8)
    near = np.empty(scratch_size(geometry, 0), dtype=np.int64)
    rng = np.random.default_rng(7)
    seen = 0
    for x, y, heading in rng.uniform([0.05, 0.05, -math.pi], [0.95, 0.95, math.pi], (3000, 3)):
        c, s = math.cos(heading), math.sin(heading)
        sense(x, y, c, s, 8, geometry, np.zeros((1, 0, 3)), 0, 0, -1, out, near)
        want = _full_ray_cast(world, segments, circles, x, y, heading)
        np.testing.assert_allclose(out, want, rtol=0, atol=1e-12)
        seen += int(np.count_nonzero(want))
    assert seen > 100


def _full_ray_cast(world, segments, circles, x, y, heading):
    c, s = math.cos(heading), math.sin(heading)
    d_max = world.robot.sensor_range_m
    readings = np.zeros(8)
    for j, (px, py, _) in enumerate(world.sensor_poses):
        sx, sy = x + c * px - s * py, y + s * px + c * py
        total = 0.0
        for ux0, uy0 in world.ray_dirs[j]:
            ux, uy = c * ux0 - s * uy0, s * ux0 + c * uy0
            t = min(
                [ray_segment(sx, sy, ux, uy, *seg) for seg in segments]
                + [ray_circle(sx, sy, ux, uy, *circle) for circle in circles]
            )
            if t < d_max:
                total += (1.0 - t / d_max) ** 2
        readings[j] = min(1.0, total / world.ray_dirs.shape[1])
    return readings
