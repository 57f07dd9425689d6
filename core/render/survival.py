"""Kaplan-Meier survival curves of groups of robots, one panel per cause of death."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes

from core.render.arena import new_figure, png_bytes

#: (event times s, survival just after each) of one Kaplan-Meier curve
Curve = tuple[Sequence[float], Sequence[float]]


def step_points(curve: Curve, horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The curve as a right-continuous step function from (0, 1) to the horizon."""
    times = np.asarray(curve[0], dtype=np.float64)
    survival = np.asarray(curve[1], dtype=np.float64)
    x = np.concatenate([[0.0], times, [horizon_s]])
    y = np.concatenate([[1.0], survival, [survival[-1] if survival.size else 1.0]])
    return x, y


def render_survival(
    rows: Mapping[str, Mapping[str, tuple[Mapping[str, Curve], str]]],
    horizon_s: float,
    title: str,
) -> bytes:
    """A grid of panels: rows (e.g. arenas) by columns (e.g. all causes, then each cause), each
    panel {column: ({group: curve}, note)} drawn as steps per group, the note in its corner."""
    columns = list(next(iter(rows.values())))
    fig = new_figure((2.4 * len(columns) + 0.6, 2.5 * len(rows) + 0.6))
    axes = np.asarray(
        fig.subplots(len(rows), len(columns), sharex=True, sharey=True, squeeze=False)
    )
    for r, (row, panels) in enumerate(rows.items()):
        for c, column in enumerate(columns):
            ax = axes[r, c]
            assert isinstance(ax, Axes)
            groups, note = panels[column]
            for k, (group, curve) in enumerate(groups.items()):
                x, y = step_points(curve, horizon_s)
                ax.step(x, y, where="post", color=f"C{k % 10}", lw=1.6, label=group)
            ax.text(0.97, 0.03, note, transform=ax.transAxes, ha="right", va="bottom",
                    fontsize=7)  # fmt: skip
            ax.set_xlim(0.0, horizon_s)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            if r == 0:
                ax.set_title(column, fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{row}\nshare alive", fontsize=8)
            if r == len(rows) - 1:
                ax.set_xlabel("time (s)", fontsize=8)
            ax.tick_params(labelsize=7)
    first = axes[0, 0]
    assert isinstance(first, Axes)
    first.legend(fontsize=7, loc="lower left")
    fig.suptitle(title, fontsize=10)
    return png_bytes(fig)
