"""Figures of the study report: fitness curves with bands over seeds, and bar charts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes

from core.render.arena import new_figure, png_bytes
from core.study.analysis import Band

CURVES_SIZE_IN = (9.0, 4.0)
BARS_SIZE_IN = (9.0, 4.5)


def render_fitness_curves(
    panels: Mapping[str, Mapping[str, Band]],
    ylabel: str = "fitness (m)",
    references: Mapping[str, Mapping[str, float]] | None = None,
    bands: bool = True,
) -> bytes:
    """One panel per title; per label a line (mean over seeds) and its band (lowest..highest).

    references[title] draws horizontal lines in that panel (e.g. a baseline's validation
    fitness); bands=False draws the lines only (for many curves in one panel).
    """
    fig = new_figure(CURVES_SIZE_IN)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (title, curves) in zip(axes, panels.items(), strict=True):
        assert isinstance(ax, Axes)
        palette = colormaps["tab20"] if len(curves) > 10 else None
        for k, (label, curve) in enumerate(curves.items()):
            x = np.arange(curve.mean.size)
            colour = palette(k % 20) if palette is not None else f"C{k % 10}"
            ax.plot(x, curve.mean, color=colour, lw=1.4, label=label)
            if bands:
                ax.fill_between(x, curve.low, curve.high, color=colour, alpha=0.18, lw=0)
        for k, (label, value) in enumerate((references or {}).get(title, {}).items()):
            ax.axhline(value, color="0.3", ls=("--", ":", "-.")[k % 3], lw=1.0, label=label)
        ax.set_title(title)
        ax.set_xlabel("generation")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncols=2 if len(curves) > 8 else 1)
    return png_bytes(fig)


def render_bars(
    labels: Sequence[str],
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    ylabel: str,
    title: str,
) -> bytes:
    """Grouped bars: per series (mean, sd) for every label."""
    fig = new_figure(BARS_SIZE_IN)
    ax = fig.subplots()
    assert isinstance(ax, Axes)
    x = np.arange(len(labels))
    width = 0.8 / max(len(series), 1)
    for k, (name, (means, sds)) in enumerate(series.items()):
        ax.bar(
            x + (k - (len(series) - 1) / 2) * width,
            means,
            width,
            yerr=sds,
            capsize=2,
            color=f"C{k % 10}",
            label=name,
        )
    ax.set_xticks(x, labels, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return png_bytes(fig)
