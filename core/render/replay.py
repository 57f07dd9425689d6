"""The arena drawing of one replayed evaluation: every copy's trail (paper Fig. 5).

The same evaluation over time is `core.render.timeline`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from core.evaluation.evaluate import Trace
from core.render.arena import (
    WALL_COLOUR,
    draw_arena_geometry,
    draw_bodies,
    geometry_legend_handles,
    new_figure,
    png_bytes,
)
from core.render.colours import BEHAVIOUR_COLOURS, behaviour_label
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE
from core.sim.world import World

REPLAY_SIZE_IN = (8.0, 6.0)

MOVING_TRAIL_COLOUR = "#9a9a9a"


def executed_steps(trace: Trace, copy: int) -> int:
    """Steps copy ran before it terminated (all T if it survived)."""
    step = int(trace.result.termination_step[0, copy])
    return trace.active.shape[1] if step < 0 else step


def render_replay(world: World, trace: Trace, title: str | None = None) -> bytes:
    """PNG of every copy's trail coloured by the active behaviour (Fig. 5 style).

    Circles mark the starts, a square a depleted battery, a cross a collision; moving
    obstacles' trails are faint.
    """
    fig = new_figure(REPLAY_SIZE_IN)
    ax = fig.add_subplot()
    draw_arena_geometry(ax, world)
    for k in range(trace.moving_obstacles.shape[1]):
        path = trace.moving_obstacles[:, k, :2]
        ax.plot(path[:, 0], path[:, 1], color=MOVING_TRAIL_COLOUR, alpha=0.45, lw=0.8)
    codes = trace.result.behaviours
    palette = [BEHAVIOUR_COLOURS[c] for c in codes]
    segments: list[np.ndarray] = []
    colours: list[str] = []
    for c in range(trace.poses.shape[0]):
        n = executed_steps(trace, c)
        xy = trace.poses[c, : n + 1, :2]
        active = trace.active[c, :n]
        keep = active >= 0
        segments.extend(np.stack([xy[:-1], xy[1:]], axis=1)[keep])
        colours.extend(palette[int(a)] for a in active[keep])
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.6, zorder=2.5))
    draw_bodies(ax, world, trace.poses[:, 0], WALL_COLOUR, fill_alpha=0.0)
    ends = np.array([trace.poses[c, executed_steps(trace, c), :2] for c in range(len(trace.poses))])
    reasons = trace.result.termination[0]
    collided = np.isin(reasons, (COLLIDED_WALL_OR_OBSTACLE, COLLIDED_MOVING_OBSTACLE))
    battery = reasons == BATTERY_DEPLETED
    ax.scatter(ends[battery, 0], ends[battery, 1], marker="s", s=50, c="black", zorder=5)
    ax.scatter(
        ends[collided, 0], ends[collided, 1], marker="x", s=60, linewidths=2.0, c="black", zorder=5
    )

    handles: list[Patch | Line2D] = [
        Line2D([], [], color=BEHAVIOUR_COLOURS[c], lw=2.0, label=behaviour_label(c)) for c in codes
    ]
    handles += geometry_legend_handles()
    handles += [
        Line2D([], [], color=MOVING_TRAIL_COLOUR, alpha=0.6, label="moving obstacle trail"),
        Line2D([], [], ls="", marker="o", mfc="none", mec=WALL_COLOUR, ms=8, label="start"),
        Line2D([], [], ls="", marker="s", color="black", label="battery depleted"),
        Line2D([], [], ls="", marker="x", color="black", mew=2.0, label="collision"),
    ]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8)
    fitness = float(trace.result.fitness[0])
    ax.set_title(
        title if title is not None else f"replay: {len(trace.poses)} copies, fitness {fitness:.3f}"
    )
    return png_bytes(fig)
