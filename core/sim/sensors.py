"""IR proximity sensing and collision detection for one robot, eq. (6).

A sensor's triangular field (aperture Theta, range D) is divided into `sensor_rays` equal
angular parts; each part is the nearest obstacle surface along its centre ray, at distance d,
and adds (alpha_j / Theta) (1 - d / D)^2 with alpha_j = Theta / rays. Parts beyond D add
nothing. Only obstacles that the arena grid lists for the robot's cell, and that lie within
the robot's reach, are ray-cast at all.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from core.sim.geometry import NO_HIT, point_segment_distance, ray_circle, ray_segment

# Codes of the thing a robot ran into (TERMINATION_* in core.sim.env map these to names).
HIT_NOTHING = 0
HIT_WALL_OR_OBSTACLE = 1
HIT_MOVING_OBSTACLE = 2

# Slack of the cheap rejection tests (m): far above the rounding of metre-scale coordinates
# (1e-15), far below anything physical, so they reject only what the exact tests would.
PREFILTER_MARGIN_M = 1e-9


@njit(cache=True, error_model="numpy")
def scratch_size(geometry: tuple[Any, ...], n_movers: int) -> int:
    """Length of the `near` scratch array `sense` needs: twice the most objects any cell lists."""
    seg_start = geometry[10]
    circle_start = geometry[12]
    most = 0
    for cell in range(seg_start.shape[0] - 1):
        count = seg_start[cell + 1] - seg_start[cell] + circle_start[cell + 1] - circle_start[cell]
        most = max(most, count)
    return 2 * (most + n_movers)


@njit(cache=True, inline="always", error_model="numpy")
def _segment_beyond(px: float, py: float, bounds: np.ndarray, item: int, limit: float) -> bool:
    """Whether point p is certainly farther than limit from segment item: outside its bounding
    box grown by limit, or farther than limit from its line."""
    if px < bounds[item, 0] - limit or px > bounds[item, 2] + limit:
        return True
    if py < bounds[item, 1] - limit or py > bounds[item, 3] + limit:
        return True
    return abs(bounds[item, 4] * px + bounds[item, 5] * py - bounds[item, 6]) > limit


@njit(cache=True, inline="always", error_model="numpy")
def _circle_beyond(px: float, py: float, cx: float, cy: float, radius_plus_limit: float) -> bool:
    """Whether point p is certainly farther than limit from the circle around c."""
    dx = px - cx
    dy = py - cy
    return dx * dx + dy * dy > radius_plus_limit * radius_plus_limit


@njit(cache=True, error_model="numpy")
def sense(
    x: float,
    y: float,
    c: float,
    s: float,
    n_sensors: int,
    geometry: tuple[Any, ...],
    movers: np.ndarray,
    frame: int,
    n_movers: int,
    skip_mover: int,
    out: np.ndarray,
    near: np.ndarray,
) -> int:
    """Write the readings of the first n_sensors sensors to out; return a HIT_* code.

    (c, s) are the cosine and sine of the robot's heading (the caller's drive step reuses
    them). movers[frame] holds the centres (x, y) of moving Khepera-like obstacles of radius
    body_radius (indexed here, not sliced by the caller: a slice costs two atomic reference
    counts per call); mover skip_mover (or -1) is the sensing robot itself. near is int64
    scratch space of `scratch_size` entries. geometry is `World.geometry` (robot sensors and
    indexed arena).
    Every distance that decides something is computed exactly; a cheap conservative test
    (bounding boxes, lines, squared distances, with PREFILTER_MARGIN_M to spare) only skips
    objects that the exact test would certainly reject, so it changes no result.
    """
    (
        sensor_poses,
        ray_dirs,
        sensor_range,
        body_radius,
        reach,
        segments,
        circles,
        cell_size,
        nx,
        ny,
        seg_start,
        seg_items,
        circle_start,
        circle_items,
        bounds,
    ) = geometry
    for j in range(n_sensors):
        out[j] = 0.0
    ix = min(nx - 1, max(0, int(x / cell_size)))
    iy = min(ny - 1, max(0, int(y / cell_size)))
    cell = iy * nx + ix
    n_seg = segments.shape[0]
    n_circle = circles.shape[0]
    seen = near.shape[0] // 2  # near[seen:] lists the objects one sensor sees
    n_near = 0
    hit = HIT_NOTHING
    # Contact needs d < body_radius, being listed d < reach: nothing beyond both matters.
    touch = max(reach, body_radius) + PREFILTER_MARGIN_M
    for k in range(seg_start[cell], seg_start[cell + 1]):
        item = seg_items[k]
        if _segment_beyond(x, y, bounds, item, touch):
            continue
        d = point_segment_distance(
            x, y, segments[item, 0], segments[item, 1], segments[item, 2], segments[item, 3]
        )
        if d < body_radius:
            hit = HIT_WALL_OR_OBSTACLE
        if d < reach:
            near[n_near] = item
            n_near += 1
    for k in range(circle_start[cell], circle_start[cell + 1]):
        item = circle_items[k]
        if _circle_beyond(x, y, circles[item, 0], circles[item, 1], circles[item, 2] + touch):
            continue
        d = math.hypot(x - circles[item, 0], y - circles[item, 1]) - circles[item, 2]
        if d < body_radius:
            hit = HIT_WALL_OR_OBSTACLE
        if d < reach:
            near[n_near] = n_seg + item
            n_near += 1
    for item in range(n_movers):
        if item == skip_mover:
            continue
        cx = movers[frame, item, 0]
        cy = movers[frame, item, 1]
        if _circle_beyond(x, y, cx, cy, body_radius + touch):
            continue
        d = math.hypot(x - cx, y - cy) - body_radius
        if d < body_radius and hit == HIT_NOTHING:
            hit = HIT_MOVING_OBSTACLE
        if d < reach:
            near[n_near] = n_seg + n_circle + item
            n_near += 1
    if n_near == 0:
        return hit

    n_rays = ray_dirs.shape[1]
    sight = sensor_range + PREFILTER_MARGIN_M
    for j in range(n_sensors):
        sx = x + c * sensor_poses[j, 0] - s * sensor_poses[j, 1]
        sy = y + s * sensor_poses[j, 0] + c * sensor_poses[j, 1]
        # Only objects within range of this sensor's position can contribute.
        n_seen = 0
        for k in range(n_near):
            item = near[k]
            if item < n_seg:
                if _segment_beyond(sx, sy, bounds, item, sight):
                    continue
                d = point_segment_distance(
                    sx,
                    sy,
                    segments[item, 0],
                    segments[item, 1],
                    segments[item, 2],
                    segments[item, 3],
                )
            elif item < n_seg + n_circle:
                q = item - n_seg
                if _circle_beyond(sx, sy, circles[q, 0], circles[q, 1], circles[q, 2] + sight):
                    continue
                d = math.hypot(sx - circles[q, 0], sy - circles[q, 1]) - circles[q, 2]
            else:
                q = item - n_seg - n_circle
                cx = movers[frame, q, 0]
                cy = movers[frame, q, 1]
                if _circle_beyond(sx, sy, cx, cy, body_radius + sight):
                    continue
                d = math.hypot(sx - cx, sy - cy) - body_radius
            if d < sensor_range:
                near[seen + n_seen] = item
                n_seen += 1
        if n_seen == 0:
            continue
        total = 0.0
        for r in range(n_rays):
            ux = c * ray_dirs[j, r, 0] - s * ray_dirs[j, r, 1]
            uy = s * ray_dirs[j, r, 0] + c * ray_dirs[j, r, 1]
            nearest = NO_HIT
            for k in range(n_seen):
                item = near[seen + k]
                if item < n_seg:
                    t = ray_segment(
                        sx,
                        sy,
                        ux,
                        uy,
                        segments[item, 0],
                        segments[item, 1],
                        segments[item, 2],
                        segments[item, 3],
                    )
                elif item < n_seg + n_circle:
                    q = item - n_seg
                    t = ray_circle(sx, sy, ux, uy, circles[q, 0], circles[q, 1], circles[q, 2])
                else:
                    q = item - n_seg - n_circle
                    cx = movers[frame, q, 0]
                    cy = movers[frame, q, 1]
                    t = ray_circle(sx, sy, ux, uy, cx, cy, body_radius)
                nearest = min(nearest, t)
            if nearest < sensor_range:
                fall_off = 1.0 - nearest / sensor_range
                total += fall_off * fall_off
        out[j] = min(1.0, total / n_rays)
    return hit
