"""Arenas as data: walls, stationary obstacles and start poses (paper Sect. III-B, Fig. 3).

`Arena` is the validated, user-suppliable description (a spec may carry one); `CompiledArena`
is its flat-array form with a uniform grid that lists, per cell, only the obstacles a robot in
that cell can touch or sense, so the sensor kernel never tests every obstacle.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from core.fields import Line, SpecModel, Text
from core.sim.geometry import point_segment_distance

MAX_OBSTACLES = 64
MAX_POLYGON_VERTICES = 32
MAX_START_POSES = 64
MAX_MOVING_OBSTACLES = 16
MAX_ARENA_SIDE_M = 10.0
START_CLEARANCE_M = 0.03  # body radius plus a few millimetres


class Circle(SpecModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    center: tuple[float, float]
    radius: float = Field(gt=0.0, le=MAX_ARENA_SIDE_M)


class Obstacle(SpecModel):
    """A stationary obstacle: exactly one of a closed polygon (metres) or a circle."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    polygon: tuple[tuple[float, float], ...] | None = Field(
        default=None, min_length=3, max_length=MAX_POLYGON_VERTICES
    )
    circle: Circle | None = None

    @model_validator(mode="after")
    def _exactly_one_shape(self) -> Obstacle:
        if (self.polygon is None) == (self.circle is None):
            raise ValueError("an obstacle needs exactly one of 'polygon' or 'circle'")
        return self

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies inside the obstacle (even-odd rule for polygons)."""
        if self.circle is not None:
            cx, cy = self.circle.center
            return math.hypot(x - cx, y - cy) < self.circle.radius
        inside = False
        for ax, ay, bx, by in self.segments():
            if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
                inside = not inside
        return inside

    def segments(self) -> list[tuple[float, float, float, float]]:
        if self.polygon is None:
            return []
        pts = self.polygon
        return [(*pts[k], *pts[(k + 1) % len(pts)]) for k in range(len(pts))]


class Arena(SpecModel):
    """A rectangular walled arena (origin at the lower-left corner), no periodic boundaries."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: Line = Field(default="custom", max_length=80)
    description: Text = Field(default="", max_length=2000)
    width_m: float = Field(gt=0.2, le=MAX_ARENA_SIDE_M)
    height_m: float = Field(gt=0.2, le=MAX_ARENA_SIDE_M)
    obstacles: tuple[Obstacle, ...] = Field(default=(), max_length=MAX_OBSTACLES)
    robot_starts: tuple[tuple[float, float, float], ...] = Field(
        min_length=1, max_length=MAX_START_POSES, description="(x_m, y_m, heading_deg)"
    )
    moving_obstacle_starts: tuple[tuple[float, float, float], ...] = Field(
        default=(), max_length=MAX_MOVING_OBSTACLES, description="(x_m, y_m, heading_deg)"
    )

    @model_validator(mode="after")
    def _geometry_is_consistent(self) -> Arena:
        for k, obstacle in enumerate(self.obstacles):
            points = obstacle.polygon or (obstacle.circle.center,)  # type: ignore[union-attr]
            for x, y in points:
                if not (0.0 <= x <= self.width_m and 0.0 <= y <= self.height_m):
                    raise ValueError(
                        f"obstacles[{k}] has the point ({x}, {y}) outside the arena "
                        f"[0, {self.width_m}] x [0, {self.height_m}]; move it inside"
                    )
        compiled_segments, circles = _segments_and_circles(self)
        starts = [("robot_starts", k, p) for k, p in enumerate(self.robot_starts)]
        starts += [
            ("moving_obstacle_starts", k, p) for k, p in enumerate(self.moving_obstacle_starts)
        ]
        for field_name, k, (x, y, _) in starts:
            where = f"{field_name}[{k}] = ({x}, {y})"
            if not (0.0 < x < self.width_m and 0.0 < y < self.height_m):
                raise ValueError(f"{where} lies outside the arena; move it inside the walls")
            if any(o.contains(x, y) for o in self.obstacles):
                raise ValueError(f"{where} lies inside an obstacle; move it into free space")
            clearance = _clearance(x, y, compiled_segments, circles)
            if clearance < START_CLEARANCE_M:
                raise ValueError(
                    f"{where} is {clearance:.3f} m from a wall or obstacle; start poses need "
                    f"at least {START_CLEARANCE_M} m of clearance"
                )
        # Copies never meet each other, but every robot meets every moving obstacle.
        movers = list(enumerate(self.moving_obstacle_starts))
        others = [("robot_starts", k, p) for k, p in enumerate(self.robot_starts)]
        others += [("moving_obstacle_starts", k, p) for k, p in movers]
        for j, (mx, my, _) in movers:
            for field_name, k, (x, y, _) in others:
                if field_name == "moving_obstacle_starts" and k <= j:
                    continue
                if math.hypot(x - mx, y - my) < 2 * START_CLEARANCE_M:
                    raise ValueError(
                        f"moving_obstacle_starts[{j}] and {field_name}[{k}] are closer than "
                        f"{2 * START_CLEARANCE_M} m: the robots would start in contact; move one"
                    )
        return self


def arena_segments_and_circles(arena: Arena) -> tuple[np.ndarray, np.ndarray]:
    """The arena's walls and polygon edges (n, 4) x1, y1, x2, y2, and its circles (m, 3)."""
    return _segments_and_circles(arena)


def _segments_and_circles(arena: Arena) -> tuple[np.ndarray, np.ndarray]:
    w, h = arena.width_m, arena.height_m
    segments = [(0.0, 0.0, w, 0.0), (w, 0.0, w, h), (w, h, 0.0, h), (0.0, h, 0.0, 0.0)]
    circles = []
    for obstacle in arena.obstacles:
        segments.extend(obstacle.segments())
        if obstacle.circle is not None:
            circles.append((*obstacle.circle.center, obstacle.circle.radius))
    return (
        np.array(segments, dtype=np.float64).reshape(-1, 4),
        np.array(circles, dtype=np.float64).reshape(-1, 3),
    )


def _clearance(x: float, y: float, segments: np.ndarray, circles: np.ndarray) -> float:
    distance = math.inf
    for ax, ay, bx, by in segments:
        distance = min(distance, point_segment_distance(x, y, ax, ay, bx, by))
    for cx, cy, radius in circles:
        distance = min(distance, math.hypot(x - cx, y - cy) - radius)
    return distance


@dataclass(frozen=True)
class CompiledArena:
    """Flat arrays for the kernels. Grid cell c lists segments seg_items[seg_start[c]:...]."""

    arena: Arena
    segments: np.ndarray  # (n, 4) x1, y1, x2, y2
    segment_bounds: np.ndarray  # (n, 7) x_min, y_min, x_max, y_max, unit normal (nx, ny), n.p
    circles: np.ndarray  # (m, 3) x, y, radius
    cell_size_m: float
    nx: int
    ny: int
    seg_start: np.ndarray
    seg_items: np.ndarray
    circle_start: np.ndarray
    circle_items: np.ndarray
    robot_starts: np.ndarray  # (k, 3) x, y, heading_rad
    moving_starts: np.ndarray  # (j, 3)


def compile_arena(arena: Arena, reach_m: float, cell_size_m: float = 0.1) -> CompiledArena:
    """Index the arena for robots that can touch or sense up to reach_m from their centre."""
    segments, circles = _segments_and_circles(arena)
    nx = max(1, math.ceil(arena.width_m / cell_size_m))
    ny = max(1, math.ceil(arena.height_m / cell_size_m))
    # Reach from any point of a cell: the half-diagonal of the cell plus the robot's reach.
    margin = reach_m + cell_size_m * math.sqrt(0.5) + 1e-9
    seg_lists: list[list[int]] = []
    circle_lists: list[list[int]] = []
    for iy in range(ny):
        for ix in range(nx):
            cx = (ix + 0.5) * cell_size_m
            cy = (iy + 0.5) * cell_size_m
            seg_lists.append(
                [
                    k
                    for k, (ax, ay, bx, by) in enumerate(segments)
                    if point_segment_distance(cx, cy, ax, ay, bx, by) <= margin
                ]
            )
            circle_lists.append(
                [
                    k
                    for k, (ox, oy, r) in enumerate(circles)
                    if math.hypot(cx - ox, cy - oy) - r <= margin
                ]
            )
    seg_start, seg_items = _csr(seg_lists)
    circle_start, circle_items = _csr(circle_lists)
    return CompiledArena(
        arena=arena,
        segments=segments,
        segment_bounds=_segment_bounds(segments),
        circles=circles,
        cell_size_m=cell_size_m,
        nx=nx,
        ny=ny,
        seg_start=seg_start,
        seg_items=seg_items,
        circle_start=circle_start,
        circle_items=circle_items,
        robot_starts=_poses(arena.robot_starts),
        moving_starts=_poses(arena.moving_obstacle_starts),
    )


def _segment_bounds(segments: np.ndarray) -> np.ndarray:
    """Per segment its bounding box and its line (unit normal n, offset n.p): a point farther
    than L from either is farther than L from the segment, the sensor kernel's cheap reject.
    A zero-length segment gets n = 0, which rejects nothing."""
    a, b = segments[:, :2], segments[:, 2:]
    edge = b - a
    length = np.hypot(edge[:, 0], edge[:, 1])
    safe = np.where(length > 0.0, length, 1.0)
    normal = np.where(length[:, None] > 0.0, np.stack([-edge[:, 1], edge[:, 0]], axis=1), 0.0)
    normal = normal / safe[:, None]
    offset = np.einsum("ij,ij->i", normal, a)
    return np.ascontiguousarray(
        np.column_stack([np.minimum(a, b), np.maximum(a, b), normal, offset]), dtype=np.float64
    )


def _csr(lists: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    start = np.zeros(len(lists) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(items) for items in lists])
    items = np.array([k for items in lists for k in items], dtype=np.int64)
    return start, items


def _poses(poses: tuple[tuple[float, float, float], ...]) -> np.ndarray:
    out = np.array(poses, dtype=np.float64).reshape(-1, 3)
    out[:, 2] = np.radians(out[:, 2])
    return out


@lru_cache(maxsize=4)
def builtin_arena(name: str) -> Arena:
    """A built-in arena, read from core/sim/arenas/<name>.json."""
    if name not in BUILTIN_ARENAS:
        raise ValueError(f"no built-in arena {name!r}; choose one of {list(BUILTIN_ARENAS)}")
    text = resources.files("core.sim").joinpath(f"arenas/{name}.json").read_text()
    return Arena.model_validate(json.loads(text))


#: The built-in arenas: `default` (every run trains, tunes, selects and validates in it) and
#: `held_out` (no run trains, tunes or selects in it; only the broader validation meets it).
BUILTIN_ARENAS = ("default", "held_out")


def default_arena() -> Arena:
    """The built-in arena, read from core/sim/arenas/default.json."""
    return builtin_arena("default")


def held_out_arena() -> Arena:
    """The held-out arena variant (core/sim/arenas/held_out.json, docs/MODEL.md sect. 6):
    the default arena's size, walls and numbers of start poses, other stationary obstacles;
    used for validation only, never for training, tuning or selection."""
    return builtin_arena("held_out")
