"""One copy of a replayed evaluation over time: active behaviour, utilities, battery and
abstract variables, drawn only up to the moment that robot ended.

After a collision or an empty battery nothing more is drawn: a dotted line marks the end and
the rest of the evaluation is greyed. Behaviour B's band, utility and abstract variable x[B]
all use B's colour (`core.render.colours`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from core.evaluation.evaluate import Trace
from core.evaluation.outcome import copy_outcomes
from core.render.arena import new_figure, png_bytes
from core.render.colours import behaviour_colour, behaviour_label
from core.sim.arena import Arena

TIMELINE_SIZE_IN = (8.0, 7.0)
END_COLOUR = "#444444"
AFTER_END_COLOUR = "#d9d9d9"
END_MARKER_GID = "end-marker"
# Abstract variables with no behaviour named: greys, told apart by their dashes.
UNNAMED_ABSTRACT_COLOURS = ("#555555", "#888888", "#aaaaaa")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True in a 1-D boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [(int(a), int(b - a)) for a, b in zip(starts, stops, strict=True)]


def timeline_figure(
    trace: Trace,
    copy: int = 0,
    abstract_behaviours: Sequence[str] | None = None,
    arena: Arena | None = None,
    window_s: tuple[float, float] | None = None,
) -> Figure:
    """The timeline of one copy as a matplotlib Figure (see `render_timeline`)."""
    if not 0 <= copy < trace.poses.shape[0]:
        raise ValueError(f"copy={copy} is out of range; the trace has {trace.poses.shape[0]}")
    n_abstract = trace.abstract.shape[2]
    if abstract_behaviours is not None and len(abstract_behaviours) != n_abstract:
        raise ValueError(
            f"abstract_behaviours has {len(abstract_behaviours)} codes for {n_abstract} "
            "abstract variables; pass genome_layout(spec.organiser).utility_behaviours"
        )
    codes = trace.result.behaviours
    dt = trace.dt_s
    outcome = copy_outcomes(trace, arena)[copy]
    n = outcome.steps
    end_s = outcome.end_s
    total_s = max(trace.active.shape[1] * dt, dt)
    t_steps = np.arange(n) * dt
    fig = new_figure(TIMELINE_SIZE_IN)
    band, util, energy = fig.subplots(3, 1, sharex=True, height_ratios=(1.0, 2.0, 1.6))
    assert isinstance(band, Axes) and isinstance(util, Axes) and isinstance(energy, Axes)

    active = trace.active[copy, :n]
    for k, code in enumerate(codes):
        spans = [(a * dt, length * dt) for a, length in _runs(active == k)]
        band.broken_barh(spans, (k - 0.4, 0.8), facecolors=behaviour_colour(code))
    band.set_yticks(range(len(codes)), codes)
    band.set_ylim(-0.6, len(codes) - 0.4)
    band.invert_yaxis()
    band.set_ylabel("active")
    band.set_title(f"copy {copy}: {outcome.describe()}", fontsize=10)

    for k, code in enumerate(codes):
        util.plot(
            t_steps,
            trace.utilities[copy, :n, k],
            color=behaviour_colour(code),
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
    lines: list[Line2D | Patch] = list(energy.get_lines())
    if n_abstract:
        twin = energy.twinx()
        for k in range(n_abstract):
            if abstract_behaviours is None:
                label = f"x{k}"
                colour = UNNAMED_ABSTRACT_COLOURS[k % len(UNNAMED_ABSTRACT_COLOURS)]
            else:
                label = f"x[{abstract_behaviours[k]}]"
                colour = behaviour_colour(abstract_behaviours[k])
            twin.plot(t_steps, trace.abstract[copy, :n, k], ls="--", lw=1.0, color=colour)
            twin.get_lines()[-1].set_label(label)
        twin.set_ylabel("abstract variables")
        # Keep the battery line above the abstract variables' axes.
        energy.set_zorder(twin.get_zorder() + 1)
        energy.patch.set_visible(False)
        lines += twin.get_lines()
    if outcome.ending != "survived":
        for ax in (band, util, energy):
            ax.axvspan(end_s, total_s, color=AFTER_END_COLOUR, alpha=0.6, lw=0, zorder=0)
            ax.axvline(end_s, color=END_COLOUR, ls=":", lw=1.5, gid=END_MARKER_GID)
        band.text(
            (end_s + total_s) / 2,
            (len(codes) - 1) / 2,
            "collided" if outcome.ending == "collided" else "battery empty",
            ha="center",
            va="center",
            color=END_COLOUR,
            fontsize=9,
        )
        lines.append(Patch(color=AFTER_END_COLOUR, label=f"after the end ({end_s:.2f} s)"))
    fig.legend(handles=lines, loc="outside right lower", fontsize=8)
    energy.set_xlim(0.0, total_s)
    if window_s is not None:
        _zoom(trace, copy, n, window_s, util, energy)
        energy.set_xlim(*window_s)
    return fig


def _zoom(
    trace: Trace, copy: int, n: int, window_s: tuple[float, float], util: Axes, bottom: Axes
) -> None:
    """Show window_s only: every step as a point, the utilities' axis fitted to the window."""
    start, stop = (round(t / trace.dt_s) for t in window_s)
    start, stop = max(0, start), min(n, max(stop, start + 1))
    if stop > start:
        shown = trace.utilities[copy, start:stop]
        low, high = float(shown.min()), float(shown.max())
        pad = 0.05 * (high - low) or 0.5
        util.set_ylim(low - pad, high + pad)
    for line in util.get_lines():
        line.set_marker(".")
        line.set_markersize(3)
    bottom.set_xlabel(f"time (s): {window_s[0]:.1f}-{window_s[1]:.1f} s of the evaluation")


def busiest_window(trace: Trace, copy: int, length_s: float) -> tuple[float, float]:
    """The length_s seconds of the copy's executed steps with the most behaviour switches."""
    active = trace.active[copy]
    ended = np.flatnonzero(active < 0)
    n = int(ended[0]) if ended.size else active.size
    steps = max(1, round(length_s / trace.dt_s))
    switches = np.concatenate([[0], (np.diff(active[:n]) != 0).astype(np.int64)])
    if n <= steps:
        return 0.0, steps * trace.dt_s
    counts = np.convolve(switches, np.ones(steps, dtype=np.int64), mode="valid")
    first = int(np.argmax(counts))  # the earliest of the busiest windows
    return first * trace.dt_s, (first + steps) * trace.dt_s


def render_timeline(
    trace: Trace,
    copy: int = 0,
    abstract_behaviours: Sequence[str] | None = None,
    arena: Arena | None = None,
    window_s: tuple[float, float] | None = None,
) -> bytes:
    """PNG of one copy over time (s): active behaviour, utilities, battery and abstract variables.

    window_s=(start, stop) zooms into those seconds (each step a point; see `busiest_window`).

    abstract_behaviours names the behaviour of each abstract variable, in order
    (`genome_layout(spec.organiser).utility_behaviours`): x[B] is drawn in B's colour; without
    it they are x0, x1, ... in greys. arena (`spec.resolved_arena()`) lets the title say
    whether a collision was with the wall or an obstacle.
    """
    return png_bytes(timeline_figure(trace, copy, abstract_behaviours, arena, window_s))
