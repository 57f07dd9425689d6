"""Compiled 2-D geometry primitives: distances and ray intersections (metres, radians)."""

from __future__ import annotations

import math

from numba import njit

NO_HIT = math.inf


@njit(cache=True, inline="always", error_model="numpy")
def point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Euclidean distance from point p to the segment a-b."""
    ex = bx - ax
    ey = by - ay
    length2 = ex * ex + ey * ey
    t = 0.0
    if length2 > 0.0:
        t = ((px - ax) * ex + (py - ay) * ey) / length2
        t = min(1.0, max(0.0, t))
    dx = ax + t * ex - px
    dy = ay + t * ey - py
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always", error_model="numpy")
def ray_segment(
    px: float, py: float, ux: float, uy: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Distance along the unit ray p + t u to segment a-b, or NO_HIT."""
    ex = bx - ax
    ey = by - ay
    denom = ux * ey - uy * ex
    if abs(denom) < 1e-15:
        return NO_HIT
    qx = ax - px
    qy = ay - py
    t = (qx * ey - qy * ex) / denom
    along = (qx * uy - qy * ux) / denom
    if t < 0.0 or along < 0.0 or along > 1.0:
        return NO_HIT
    return t


@njit(cache=True, inline="always", error_model="numpy")
def ray_circle(
    px: float, py: float, ux: float, uy: float, cx: float, cy: float, radius: float
) -> float:
    """Distance along the unit ray p + t u to the circle's boundary, or NO_HIT."""
    qx = cx - px
    qy = cy - py
    along = qx * ux + qy * uy
    perp2 = qx * qx + qy * qy - along * along
    r2 = radius * radius
    if perp2 > r2:
        return NO_HIT
    half = math.sqrt(r2 - perp2)
    t = along - half
    if t < 0.0:
        t = along + half  # origin inside the circle: the far boundary
        if t < 0.0:
            return NO_HIT
    return t
