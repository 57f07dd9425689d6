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


SMALL_PANEL_IN = (2.3, 1.9)


def render_small_multiples(
    panels: Mapping[str, Mapping[str, Band]],
    columns: int = 4,
    ylabel: str = "fitness (m)",
    title: str = "",
) -> bytes:
    """One small panel per title, all on one shared x and y axis (Tufte's small multiples):
    per label a line (mean over seeds) and its band (lowest to highest seed)."""
    rows = max(1, -(-len(panels) // columns))
    fig = new_figure((SMALL_PANEL_IN[0] * columns + 0.6, SMALL_PANEL_IN[1] * rows + 0.8))
    axes = fig.subplots(rows, columns, squeeze=False, sharex=True, sharey=True)
    labels: list[str] = []
    for ax, (name, curves) in zip(axes.flat, panels.items(), strict=False):
        assert isinstance(ax, Axes)
        for k, (label, curve) in enumerate(curves.items()):
            x = np.arange(curve.mean.size)
            colour = f"C{k % 10}"
            ax.plot(x, curve.mean, color=colour, lw=1.1, label=label)
            ax.fill_between(x, curve.low, curve.high, color=colour, alpha=0.2, lw=0)
            if label not in labels:
                labels.append(label)
        ax.set_title(name, fontsize=8, pad=2)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel(ylabel, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("generation", fontsize=8)
    first = axes.flat[0]
    fig.legend(handles=first.get_lines(), loc="outside lower center", ncols=len(labels), fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    return png_bytes(fig)


def render_strips(
    samples: Mapping[str, Sequence[float]],
    intervals: Mapping[str, tuple[float, float, float]],
    references: Mapping[str, float],
    ylabel: str,
    title: str,
    reference_label: str = "hand-coded",
) -> bytes:
    """Per group: every seed's value as a dot, the mean with its interval (estimate, low, high)
    as a bar beside them, and the group's reference value as a short dash."""
    fig = new_figure((max(6.5, 0.55 * len(samples) + 1.5), 4.2))
    ax = fig.subplots()
    assert isinstance(ax, Axes)
    for k, (group, values) in enumerate(samples.items()):
        v = np.asarray(values, dtype=np.float64)
        # Seeds spread evenly across a narrow strip (no random jitter: the figure is determined).
        offsets = np.linspace(-0.12, 0.12, v.size) if v.size > 1 else np.zeros(1)
        ax.scatter(
            k - 0.1 + offsets,
            v,
            s=14,
            color="C0",
            alpha=0.8,
            lw=0,
            label="one seed" if k == 0 else "_",
        )
        if group in intervals:
            est, low, high = intervals[group]
            err = [[est - low], [high - est]] if np.isfinite([low, high]).all() else None
            ax.errorbar(
                k + 0.18,
                est,
                yerr=err,
                fmt="o",
                color="black",
                ms=4,
                capsize=3,
                lw=1.2,
                label="mean, 95 % bootstrap interval" if k == 0 else "_",
            )
        if group in references:
            ax.hlines(
                references[group],
                k - 0.3,
                k + 0.3,
                color="C3",
                lw=2.0,
                label=reference_label if k == 0 else "_",
            )
    ax.set_xticks(range(len(samples)), list(samples), rotation=45, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    return png_bytes(fig)
