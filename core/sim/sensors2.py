"""Kernel 2's IR sensing: eq. (6) with every ray of the robot in one SIMD loop.

`core.sim.sensors.sense` (kernel 1) walks sensor by sensor and object by object with
branches. Here the robot's 8 x 5 rays are the lanes of the loops: for each object near the
robot (found as kernel 1 finds them, through the arena grid), one branch-free loop over all
rays computes whether the ray's sensor is within range D of the object (kernel 1's test) and
where the ray hits it, keeping the nearest hit per ray under that mask; the compiler turns
these loops into packed AVX-512 instructions (docs/PERFORMANCE.md). The tests per ray are
kernel 1's, with squared distances against D and one division per ray-segment test where
kernel 1 has three: a reading may differ from kernel 1's in the last bits (and, where a
distance lies within rounding of D, by one ray's term). The step loops call `sense_arena`,
the same code on the arena unpacked once, which numba compiles without reference counting.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from core.sim.geometry import point_segment_distance
from core.sim.sensors import (
    HIT_MOVING_OBSTACLE,
    HIT_NOTHING,
    HIT_WALL_OR_OBSTACLE,
    PREFILTER_MARGIN_M,
    _circle_beyond,
    _segment_beyond,
)

# Rows of `ray_table` and of the per-ray work array.
ORIGIN_X = 0  # sensor position in the robot frame (table) / the world (work)
ORIGIN_Y = 1
DIR_X = 2  # ray direction in the robot frame (table) / the world (work)
DIR_Y = 3
# work only: the nearest hit so far, in two rows that each object's loop reads one of and
# writes the other (see `sense_arena`)
NEAREST = 4
NEAREST_NEXT = 5
SEEN = 6  # work only: each ray's term of eq. (6)
N_WORK_ROWS = 7


@njit(cache=True, error_model="numpy")
def ray_table(geometry: tuple[Any, ...]) -> np.ndarray:
    """(4, n_sensors * n_rays): each ray's sensor position and direction in the robot frame,
    ray k of sensor j in column j * n_rays + k."""
    sensor_poses = geometry[0]
    ray_dirs = geometry[1]
    n_sensors = sensor_poses.shape[0]
    n_rays = ray_dirs.shape[1]
    table = np.zeros((4, n_sensors * n_rays))
    for j in range(n_sensors):
        for k in range(n_rays):
            i = j * n_rays + k
            table[ORIGIN_X, i] = sensor_poses[j, 0]
            table[ORIGIN_Y, i] = sensor_poses[j, 1]
            table[DIR_X, i] = ray_dirs[j, k, 0]
            table[DIR_Y, i] = ray_dirs[j, k, 1]
    return table


@njit(cache=True, error_model="numpy")
def arena(geometry: tuple[Any, ...]):  # type: ignore[no-untyped-def]
    """The arrays and scalars of `geometry` that `sense_arena` reads, in its order (after
    n_sensors): n_rays, sensor_range, body_radius, reach, segments, circles, cell_size, nx,
    ny, seg_start, seg_items, circle_start, circle_items, bounds."""
    (
        _,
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
    return (
        ray_dirs.shape[1],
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
    )


@njit(cache=True, error_model="numpy")
def sense_v2(  # type: ignore[no-untyped-def]
    x,
    y,
    c,
    s,
    n_sensors,
    geometry,
    movers,
    frame,
    n_movers,
    out,
    near,
    table,
    work,
):
    """`core.sim.sensors.sense`'s readings (first n_sensors sensors) and HIT_* code.

    table is `ray_table(geometry)`; work is float scratch (N_WORK_ROWS, n_sensors * n_rays);
    near is int64 scratch of `scratch_size` entries. No mover is skipped (evaluated robots
    are not among the movers). A step loop calls `sense_arena` instead, the same code on
    the arena unpacked once, without reference counting."""
    (
        n_rays,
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
    ) = arena(geometry)
    return sense_arena(
        x,
        y,
        c,
        s,
        n_sensors,
        n_rays,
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
        movers,
        frame,
        n_movers,
        out,
        near,
        table,
        work,
    )


@njit(cache=True, inline="always", error_model="numpy")
def sense_arena(  # type: ignore[no-untyped-def]
    x,
    y,
    c,
    s,
    n_sensors,
    n_rays,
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
    movers,
    frame,
    n_movers,
    out,
    near,
    table,
    work,
):
    """`sense_v2` on the arena's arrays (`arena(geometry)`, unpacked once per rollout):
    the step loops call this one. numba inlines it into them (`inline="always"`): called,
    its ~110 words of arguments (each array is 7 to 11) were pushed on the stack at every
    call, memory to memory, ~100 ns per call in `_step_all` (docs/PERFORMANCE.md).

    It does no reference counting: numba counts every array it binds and its pruning pass
    removes the counts only where all of them are released in one block that follows
    every use, with no other release between. Hence the per-object ray loops are written
    out here (called as functions they add error exits; inlined by numba they bind `work`
    anew inside the loop), there is one return, and every array is read once more right
    before it (`alive`), so that numba releases them all there. Otherwise 7 to 9
    NRT_incref and 7 to 16 NRT_decref call sites (atomic) stay, ~60 ns a call
    (docs/PERFORMANCE.md, `benchmarks/refcount_cost.py`; checked by
    tests/core/sim/test_sensors2.py)."""
    for j in range(n_sensors):
        out[j] = 0.0
    ix = min(nx - 1, max(0, int(x / cell_size)))
    iy = min(ny - 1, max(0, int(y / cell_size)))
    cell = iy * nx + ix
    n_seg = segments.shape[0]
    n_circle = circles.shape[0]
    n_near = 0
    hit = HIT_NOTHING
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
    if n_near > 0 and n_sensors > 0:
        n_lanes = n_sensors * n_rays
        range2 = sensor_range * sensor_range
        for i in range(n_lanes):
            ox = table[ORIGIN_X, i]
            oy = table[ORIGIN_Y, i]
            dx = table[DIR_X, i]
            dy = table[DIR_Y, i]
            work[ORIGIN_X, i] = x + c * ox - s * oy
            work[ORIGIN_Y, i] = y + s * ox + c * oy
            work[DIR_X, i] = c * dx - s * dy
            work[DIR_Y, i] = s * dx + c * dy
            work[NEAREST, i] = math.inf
        # Each object's loop reads the nearest hits from row `held` and writes them to the
        # other row. Updated in place, `nearest = hit if closer else nearest` is compiled to
        # a masked store (vmaskmovpd), microcoded on AMD's cores: the most sampled
        # instruction of `umevo bench evaluate` on a Zen 3, and `bench sim` ~5 % faster
        # without it (docs/PERFORMANCE.md). Between two rows it is a blend and a store: the
        # same values, bit for bit.
        held = NEAREST
        for k in range(n_near):
            item = near[k]
            into = NEAREST + NEAREST_NEXT - held
            if item < n_seg:
                ax = segments[item, 0]
                ay = segments[item, 1]
                ex = segments[item, 2] - ax
                ey = segments[item, 3] - ay
                length2 = ex * ex + ey * ey
                inv_length2 = 1.0 / length2 if length2 > 0.0 else 0.0  # 0: a point, t = 0
                for i in range(n_lanes):
                    px = work[ORIGIN_X, i]
                    py = work[ORIGIN_Y, i]
                    ux = work[DIR_X, i]
                    uy = work[DIR_Y, i]
                    # point_segment_distance(px, py, a, b) < sensor_range, squared
                    t = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) * inv_length2))
                    dx = ax + t * ex - px
                    dy = ay + t * ey - py
                    seen = dx * dx + dy * dy < range2
                    # ray_segment(px, py, ux, uy, a, b), one division
                    denom = ux * ey - uy * ex
                    inv = 1.0 / denom
                    qx = ax - px
                    qy = ay - py
                    along_ray = (qx * ey - qy * ex) * inv
                    along = (qx * uy - qy * ux) * inv
                    hits = (
                        seen
                        & (abs(denom) >= 1e-15)
                        & (along_ray >= 0.0)
                        & (along >= 0.0)
                        & (along <= 1.0)
                    )
                    nearest = work[held, i]
                    work[into, i] = along_ray if hits & (along_ray < nearest) else nearest
            else:
                if item < n_seg + n_circle:
                    q = item - n_seg
                    cx = circles[q, 0]
                    cy = circles[q, 1]
                    radius = circles[q, 2]
                else:
                    q = item - n_seg - n_circle
                    cx = movers[frame, q, 0]
                    cy = movers[frame, q, 1]
                    radius = body_radius
                r2 = radius * radius
                sight2 = (sensor_range + radius) * (sensor_range + radius)
                for i in range(n_lanes):
                    qx = cx - work[ORIGIN_X, i]
                    qy = cy - work[ORIGIN_Y, i]
                    centre2 = qx * qx + qy * qy
                    seen = centre2 < sight2
                    ux = work[DIR_X, i]
                    uy = work[DIR_Y, i]
                    along = qx * ux + qy * uy
                    perp2 = centre2 - along * along
                    half = math.sqrt(max(0.0, r2 - perp2))
                    t = along - half
                    t = t if t >= 0.0 else along + half  # inside: the far boundary
                    hits = seen & (perp2 <= r2) & (t >= 0.0)
                    nearest = work[held, i]
                    work[into, i] = t if hits & (t < nearest) else nearest
            held = into
        for i in range(n_lanes):
            nearest = work[held, i]
            fall_off = 1.0 - nearest / sensor_range
            work[SEEN, i] = fall_off * fall_off if nearest < sensor_range else 0.0
        for j in range(n_sensors):
            total = 0.0
            for k in range(n_rays):
                total += work[SEEN, j * n_rays + k]
            out[j] = min(1.0, total / n_rays)
    # Every array read here, at the one exit: numba releases them all in this block.
    alive = segments.shape[0] + circles.shape[0] + movers.shape[0] + out.shape[0]
    alive += near.shape[0] + table.shape[0] + work.shape[0]
    return hit + 0 * alive
