"""Arena and robot drawings (paper Figs. 1 and 3), plus the figure plumbing shared by `core.render`.

Every renderer builds its own `Figure` on an Agg canvas (no pyplot state, no display) at a
fixed size and dpi and returns PNG bytes without a Software tag, so equal inputs give equal
bytes.
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

from core.sim.world import N_FRONT_SENSORS, World

DPI = 100
ARENA_SIZE_IN = (7.5, 6.0)
ROBOT_SIZE_IN = (5.0, 5.0)

WALL_COLOUR = "#222222"
OBSTACLE_COLOUR = "#c8c8c8"
ROBOT_COLOUR = "#1f77b4"
MOVING_COLOUR = "#ff7f0e"
SENSOR_ALPHA = 0.18


def new_figure(size_in: tuple[float, float]) -> Figure:
    """A figure of size_in inches at `DPI` on its own Agg canvas, laid out to keep that size."""
    fig = Figure(figsize=size_in, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG bytes; no Software metadata, so the bytes depend on the drawing only."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


def size_px(size_in: tuple[float, float]) -> tuple[int, int]:
    """(width, height) in pixels of a figure of size_in inches."""
    return round(size_in[0] * DPI), round(size_in[1] * DPI)


def sensor_triangles(world: World, pose: np.ndarray, n_sensors: int | None = None) -> np.ndarray:
    """(n_sensors, 3, 2) world-frame corners of each IR field of a robot at pose (x, y, rad).

    The apex is the sensor; the far edge is straight, range_m ahead of it (paper Fig. 2).
    """
    n = world.robot.n_sensors if n_sensors is None else n_sensors
    x, y, heading = (float(v) for v in pose)
    c, s = math.cos(heading), math.sin(heading)
    local = world.sensor_poses[:n]
    sx = x + c * local[:, 0] - s * local[:, 1]
    sy = y + s * local[:, 0] + c * local[:, 1]
    direction = heading + local[:, 2]
    half = world.robot.sensor_aperture_rad / 2.0
    edge = world.robot.sensor_range_m / math.cos(half)
    out = np.empty((n, 3, 2))
    out[:, 0, 0], out[:, 0, 1] = sx, sy
    for corner, sign in ((1, -1.0), (2, 1.0)):
        out[:, corner, 0] = sx + edge * np.cos(direction + sign * half)
        out[:, corner, 1] = sy + edge * np.sin(direction + sign * half)
    return out


def draw_arena_geometry(ax: Axes, world: World) -> None:
    """Walls and stationary obstacles in metres, with equal aspect and a small margin."""
    arena = world.arena.arena
    for obstacle in arena.obstacles:
        if obstacle.polygon is not None:
            ax.add_patch(
                Polygon(
                    np.asarray(obstacle.polygon),
                    closed=True,
                    facecolor=OBSTACLE_COLOUR,
                    edgecolor=WALL_COLOUR,
                    linewidth=1.0,
                )
            )
        elif obstacle.circle is not None:
            ax.add_patch(
                Circle(
                    obstacle.circle.center,
                    obstacle.circle.radius,
                    facecolor=OBSTACLE_COLOUR,
                    edgecolor=WALL_COLOUR,
                    linewidth=1.0,
                )
            )
    ax.add_patch(
        Rectangle(
            (0.0, 0.0),
            arena.width_m,
            arena.height_m,
            fill=False,
            edgecolor=WALL_COLOUR,
            linewidth=3.0,
        )
    )
    # "datalim" keeps the laid-out box (so labels stay inside the figure) and widens the
    # limits instead; they follow the data (the walls) with a small margin.
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.03)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_bodies(
    ax: Axes,
    world: World,
    poses: np.ndarray,
    colour: str,
    fill_alpha: float = 0.35,
    zorder: float = 3.0,
) -> None:
    """Khepera bodies (circles of the body radius) with a heading tick at each pose."""
    radius = world.robot.body_radius_m
    for x, y, _ in poses:
        ax.add_patch(
            Circle(
                (float(x), float(y)),
                radius,
                facecolor=colour,
                edgecolor=colour,
                alpha=fill_alpha,
                zorder=zorder,
            )
        )
        ax.add_patch(
            Circle((float(x), float(y)), radius, fill=False, edgecolor=colour, zorder=zorder)
        )
    ticks = [((x, y), (x + radius * math.cos(h), y + radius * math.sin(h))) for x, y, h in poses]
    ax.add_collection(LineCollection(ticks, colors=WALL_COLOUR, linewidths=1.2, zorder=zorder))


def draw_sensor_fields(
    ax: Axes, world: World, poses: np.ndarray, colour: str, n_sensors: int | None = None
) -> None:
    """Each robot's IR fields as translucent triangles."""
    if len(poses) == 0:
        return
    triangles = np.concatenate([sensor_triangles(world, p, n_sensors) for p in poses])
    ax.add_collection(
        PolyCollection(
            list(triangles),
            facecolors=colour,
            edgecolors=colour,
            alpha=SENSOR_ALPHA,
            linewidths=0.5,
            zorder=2.0,
        )
    )


def geometry_legend_handles() -> list[Patch]:
    return [
        Patch(facecolor="none", edgecolor=WALL_COLOUR, linewidth=2.0, label="wall"),
        Patch(facecolor=OBSTACLE_COLOUR, edgecolor=WALL_COLOUR, label="stationary obstacle"),
    ]


def render_arena(
    world: World,
    robot_poses: np.ndarray | None = None,
    moving_poses: np.ndarray | None = None,
    show_sensor_cones: bool = True,
    title: str | None = None,
) -> bytes:
    """PNG of the arena (Fig. 3 style): walls, obstacles, robots and moving obstacles.

    Poses are (n, 3) arrays of x_m, y_m, heading_rad; by default the arena's start poses.
    Evaluated robots show all their IR fields, moving obstacles only their front six.
    """
    robots = world.arena.robot_starts if robot_poses is None else np.asarray(robot_poses)
    moving = world.arena.moving_starts if moving_poses is None else np.asarray(moving_poses)
    robots = robots.reshape(-1, 3)
    moving = moving.reshape(-1, 3)
    fig = new_figure(ARENA_SIZE_IN)
    ax = fig.add_subplot()
    draw_arena_geometry(ax, world)
    if show_sensor_cones:
        draw_sensor_fields(ax, world, robots, ROBOT_COLOUR)
        draw_sensor_fields(ax, world, moving, MOVING_COLOUR, N_FRONT_SENSORS)
    draw_bodies(ax, world, robots, ROBOT_COLOUR)
    draw_bodies(ax, world, moving, MOVING_COLOUR)
    handles: list[Patch | Line2D] = [*geometry_legend_handles()]
    handles.append(Patch(facecolor=ROBOT_COLOUR, alpha=0.6, label=f"robot ({len(robots)})"))
    handles.append(
        Patch(facecolor=MOVING_COLOUR, alpha=0.6, label=f"moving obstacle ({len(moving)})")
    )
    if show_sensor_cones:
        handles.append(Patch(facecolor=ROBOT_COLOUR, alpha=SENSOR_ALPHA, label="IR field"))
    fig.legend(handles=handles, loc="outside right upper", fontsize=8)
    ax.set_title(title if title is not None else f"arena '{world.arena.arena.name}'")
    return png_bytes(fig)


def render_robot(world: World) -> bytes:
    """PNG close-up of one Khepera (Fig. 1 style): body, wheels, IR sensors S0..S7, in mm."""
    robot = world.robot
    mm = 1000.0
    fig = new_figure(ROBOT_SIZE_IN)
    ax = fig.add_subplot()
    # Forward points up the page, as in the paper's figure.
    pose = np.array([0.0, 0.0, math.pi / 2.0])
    triangles = sensor_triangles(world, pose) * mm
    ax.add_collection(
        PolyCollection(
            list(triangles),
            facecolors=ROBOT_COLOUR,
            edgecolors=ROBOT_COLOUR,
            alpha=SENSOR_ALPHA,
            linewidths=0.5,
        )
    )
    radius = robot.body_radius_m * mm
    ax.add_patch(Circle((0.0, 0.0), radius, facecolor="#f4f4f4", edgecolor=WALL_COLOUR, lw=1.5))
    ax.plot([0.0, 0.0], [0.0, 0.8 * radius], color=WALL_COLOUR, lw=1.0)
    ax.plot([0.0], [0.8 * radius], marker="^", color=WALL_COLOUR, markersize=6)
    # Motors and wheels: black, on the lateral axis (robot y is the page's -x).
    wheel_len = 2.0 * robot.wheel_radius_m * mm
    wheel_w = 3.0
    for side in (-1.0, 1.0):
        cx = side * robot.wheel_base_m * mm / 2.0
        ax.add_patch(
            Rectangle(
                (cx - wheel_w / 2.0, -wheel_len / 2.0),
                wheel_w,
                wheel_len,
                facecolor="black",
                edgecolor="black",
            )
        )
    # Sensors: small grey rectangles facing along their heading, labelled past their field.
    label_distance = robot.sensor_range_m * mm + 7.0
    for k, (apex, sensor) in enumerate(zip(triangles[:, 0], world.sensor_poses, strict=True)):
        angle = math.pi / 2.0 + float(sensor[2])
        ax.add_patch(
            Rectangle(
                (apex[0] - 1.5, apex[1] - 3.0),
                3.0,
                6.0,
                angle=math.degrees(angle),
                rotation_point="center",
                facecolor="#808080",
                edgecolor=WALL_COLOUR,
                linewidth=0.5,
                zorder=4,
            )
        )
        ax.text(
            apex[0] + label_distance * math.cos(angle),
            apex[1] + label_distance * math.sin(angle),
            f"S{k}",
            ha="center",
            va="center",
            fontsize=9,
        )
    limit = (world.reach_m * mm) + 14.0
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_aspect("equal")
    ax.set_xlabel("mm")
    ax.set_ylabel("mm")
    ax.set_title(
        f"Khepera: body radius {radius:.1f} mm, IR range {robot.sensor_range_m * mm:.0f} mm, "
        f"aperture {math.degrees(robot.sensor_aperture_rad):.0f}°",
        fontsize=9,
    )
    ax.legend(
        handles=[
            Patch(facecolor="#808080", edgecolor=WALL_COLOUR, label="IR sensor"),
            Patch(facecolor="black", label="motor / wheel"),
            Patch(facecolor=ROBOT_COLOUR, alpha=SENSOR_ALPHA, label="IR field"),
        ],
        loc="lower right",
        fontsize=8,
    )
    return png_bytes(fig)
