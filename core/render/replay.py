"""Drawings of one replayed evaluation: trails in the arena (paper Fig. 5) and time series."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from core.behaviours.registry import BEHAVIOURS
from core.evaluation.evaluate import Trace
from core.render.arena import (
    WALL_COLOUR,
    draw_arena_geometry,
    draw_bodies,
    geometry_legend_handles,
    new_figure,
    png_bytes,
)
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE
from core.sim.world import World

REPLAY_SIZE_IN = (8.0, 6.0)
TIMELINE_SIZE_IN = (8.0, 7.0)

# One fixed colour per behaviour code, hue by family, so every figure agrees.
BEHAVIOUR_COLOURS: dict[str, str] = {
    "B1.1": "#1f77b4",
    "B1.2": "#6baed6",
    "B2.1": "#d62728",
    "B2.2": "#ff7f0e",
    "B2.3": "#8c564b",
    "B3.1": "#2ca02c",
    "B3.2": "#98df8a",
    "B4.1": "#9467bd",
    "B4.2": "#c5b0d5",
}
MOVING_TRAIL_COLOUR = "#9a9a9a"


def executed_steps(trace: Trace, copy: int) -> int:
    """Steps copy ran before it terminated (all T if it survived)."""
    step = int(trace.result.termination_step[0, copy])
    return trace.active.shape[1] if step < 0 else step


def behaviour_label(code: str) -> str:
    return f"{code} {BEHAVIOURS[code].name}"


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


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True in a 1-D boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [(int(a), int(b - a)) for a, b in zip(starts, stops, strict=True)]


def render_timeline(
    trace: Trace, copy: int = 0, abstract_labels: Sequence[str] | None = None
) -> bytes:
    """PNG of one copy over time (s): active behaviour, utilities, battery and abstract variables.

    abstract_labels names the abstract variables (default x0, x1, ...); e.g.
    [f"x[{b}]" for b in genome_layout(spec.organiser).utility_behaviours].
    """
    if not 0 <= copy < trace.poses.shape[0]:
        raise ValueError(f"copy={copy} is out of range; the trace has {trace.poses.shape[0]}")
    codes = trace.result.behaviours
    dt = trace.dt_s
    n = executed_steps(trace, copy)
    t_steps = np.arange(n) * dt
    fig = new_figure(TIMELINE_SIZE_IN)
    band, util, energy = fig.subplots(3, 1, sharex=True, height_ratios=(1.0, 2.0, 1.6))
    assert isinstance(band, Axes) and isinstance(util, Axes) and isinstance(energy, Axes)

    active = trace.active[copy, :n]
    for k, code in enumerate(codes):
        spans = [(a * dt, length * dt) for a, length in _runs(active == k)]
        band.broken_barh(spans, (k - 0.4, 0.8), facecolors=BEHAVIOUR_COLOURS[code])
    band.set_yticks(range(len(codes)), codes)
    band.set_ylim(-0.6, len(codes) - 0.4)
    band.invert_yaxis()
    band.set_ylabel("active")
    reason = int(trace.result.termination[0, copy])
    outcome = {
        BATTERY_DEPLETED: "battery depleted",
        COLLIDED_WALL_OR_OBSTACLE: "collision",
        COLLIDED_MOVING_OBSTACLE: "collision with a moving obstacle",
    }.get(reason, "survived")
    band.set_title(f"copy {copy}: {outcome} after {n * dt:.2f} s")

    for k, code in enumerate(codes):
        util.plot(
            t_steps,
            trace.utilities[copy, :n, k],
            color=BEHAVIOUR_COLOURS[code],
            lw=1.2,
            label=behaviour_label(code),
        )
    util.set_ylabel("utility")
    fig.legend(handles=util.get_lines(), loc="outside right upper", fontsize=8)

    energy.plot(
        np.arange(n + 1) * dt,
        trace.battery[copy, : n + 1],
        color="black",
        lw=1.5,
        label="battery E",
    )
    energy.set_ylim(-0.05, 1.05)
    energy.set_ylabel("battery E")
    energy.set_xlabel("time (s)")
    lines = energy.get_lines()
    n_abstract = trace.abstract.shape[2]
    labels = (
        list(abstract_labels)
        if abstract_labels is not None
        else [f"x{k}" for k in range(n_abstract)]
    )
    if len(labels) != n_abstract:
        raise ValueError(f"abstract_labels has {len(labels)} names for {n_abstract} variables")
    if n_abstract:
        twin = energy.twinx()
        for k, label in enumerate(labels):
            twin.plot(
                t_steps,
                trace.abstract[copy, :n, k],
                ls="--",
                lw=1.0,
                color=f"C{k % 10}",
                label=label,
            )
        twin.set_ylabel("abstract variables")
        # Keep the battery line above the abstract variables' axes.
        energy.set_zorder(twin.get_zorder() + 1)
        energy.patch.set_visible(False)
        lines = [*lines, *twin.get_lines()]
    fig.legend(handles=lines, loc="outside right lower", fontsize=8)
    energy.set_xlim(0.0, max(trace.active.shape[1] * dt, dt))
    return png_bytes(fig)
