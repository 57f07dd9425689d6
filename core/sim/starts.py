"""Robot start poses drawn per episode (`evaluation.start_poses: drawn`).

By default every copy starts at its arena start pose (`Arena.robot_starts`), the same in every
episode. With `drawn`, the poses of an episode are drawn from its seed: positions uniform over
the arena's free space, at least `DRAWN_CLEARANCE_M` from every wall and stationary obstacle
and `DRAWN_MOVER_CLEARANCE_M` from every moving obstacle's start, headings uniform. The draw
is a pure function of (arena, seed, count): `SeedSequence(seed, spawn_key=(STA,))` feeds a
PCG64 generator, and candidates are accepted in the order drawn.
"""

from __future__ import annotations

import math

import numpy as np

from core.rng import STREAM_STARTS
from core.sim.arena import Arena, arena_segments_and_circles

DRAWN_CLEARANCE_M = 0.05  # body radius 27.5 mm plus 22.5 mm: a robot never starts in contact
DRAWN_MOVER_CLEARANCE_M = 0.1  # two bodies plus 45 mm from a moving obstacle's start
_BATCH = 64
_MAX_BATCHES = 1000


def clearance(points: np.ndarray, segments: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """(n,) distance of each point (n, 2) to the nearest segment (m, 4) or circle (k, 3)."""
    p = points[:, None, :]
    a, b = segments[None, :, :2], segments[None, :, 2:]
    edge = b - a
    length2 = np.einsum("ijk,ijk->ij", edge, edge)
    t = np.einsum("ijk,ijk->ij", p - a, edge) / np.where(length2 > 0.0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    nearest = a + t[..., None] * edge
    distance = np.hypot(*(nearest - p).transpose(2, 0, 1)).min(axis=1)
    if len(circles):
        to_circles = np.hypot(
            points[:, None, 0] - circles[None, :, 0], points[:, None, 1] - circles[None, :, 1]
        )
        distance = np.minimum(distance, (to_circles - circles[None, :, 2]).min(axis=1))
    return np.asarray(distance)


def _inside_any(arena: Arena, points: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(points), dtype=bool)
    for obstacle in arena.obstacles:
        inside |= np.array([obstacle.contains(float(x), float(y)) for x, y in points])
    return inside


def draw_start_poses(arena: Arena, seed: int, count: int) -> np.ndarray:
    """(count, 3) start poses x_m, y_m, heading_rad for one episode, a pure function of the
    arena, the episode's seed and count. ValueError if the arena leaves too little room."""
    segments, circles = arena_segments_and_circles(arena)
    movers = np.array(arena.moving_obstacle_starts, dtype=np.float64).reshape(-1, 3)[:, :2]
    sequence = np.random.SeedSequence(entropy=int(seed), spawn_key=(STREAM_STARTS,))
    generator = np.random.Generator(np.random.PCG64(sequence))
    accepted: list[np.ndarray] = []
    for _ in range(_MAX_BATCHES):
        xy = generator.uniform((0.0, 0.0), (arena.width_m, arena.height_m), size=(_BATCH, 2))
        heading = generator.uniform(-math.pi, math.pi, size=_BATCH)
        ok = clearance(xy, segments, circles) >= DRAWN_CLEARANCE_M
        if len(movers):
            gap = np.hypot(xy[:, None, 0] - movers[None, :, 0], xy[:, None, 1] - movers[None, :, 1])
            ok &= gap.min(axis=1) >= DRAWN_MOVER_CLEARANCE_M
        ok &= ~_inside_any(arena, xy)
        for k in np.flatnonzero(ok):
            accepted.append(np.array([xy[k, 0], xy[k, 1], heading[k]]))
            if len(accepted) == count:
                return np.ascontiguousarray(np.stack(accepted))
    raise ValueError(
        f"arena {arena.name!r} leaves too little free space to draw {count} start poses "
        f"({DRAWN_CLEARANCE_M} m from walls and obstacles, {DRAWN_MOVER_CLEARANCE_M} m from "
        "moving obstacles' starts); use evaluation.start_poses: arena or a roomier arena"
    )
