"""Figures of the third edition's report: score against generation for two searches with a
baseline's band, a factorial's main effects with their intervals, and the headroom between
an oracle and a baseline with the evolved organisers inside it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes

from core.render.arena import new_figure, png_bytes

#: (generations, scores) of one run
Curve = tuple[Sequence[int], Sequence[float]]


def render_score_against_generation(
    arms: Mapping[str, Mapping[str, Curve]],
    band: tuple[float, float, float],
    band_label: str,
    ylabel: str,
    title: str,
) -> bytes:
    """Per arm one thin line per seed and the mean over seeds (thick); the baseline's mean as a
    dashed line in its shaded band (mean, low, high)."""
    fig = new_figure((9.0, 4.5))
    ax = fig.subplots()
    assert isinstance(ax, Axes)
    mean, low, high = band
    for k, (arm, runs) in enumerate(arms.items()):
        colour = f"C{k % 10}"
        curves = list(runs.values())
        for generations, scores in curves:
            ax.plot(generations, scores, color=colour, lw=0.7, alpha=0.35)
        if curves and all(list(g) == list(curves[0][0]) for g, _ in curves):
            stacked = np.asarray([s for _, s in curves], dtype=np.float64)
            ax.plot(
                curves[0][0],
                stacked.mean(axis=0),
                color=colour,
                lw=2.0,
                label=f"{arm}: mean of {len(curves)} seeds (thin: each seed)",
            )
    x0, x1 = ax.get_xlim()
    ax.axhspan(low, high, color="0.5", alpha=0.2, lw=0)
    ax.axhline(mean, color="0.3", ls="--", lw=1.0, label=band_label)
    ax.set_xlim(x0, x1)
    ax.set_xlabel("generation (equal evaluations per generation in both searches)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return png_bytes(fig)


def render_effects(
    effects: Mapping[str, tuple[float, float, float]], ylabel: str, title: str
) -> bytes:
    """One point per effect with its interval (estimate, low, high), and the zero line."""
    fig = new_figure((6.5, 4.0))
    ax = fig.subplots()
    assert isinstance(ax, Axes)
    for k, (est, low, high) in enumerate(effects.values()):
        err = [[est - low], [high - est]] if np.isfinite([low, high]).all() else None
        ax.errorbar(k, est, yerr=err, fmt="o", color="black", ms=5, capsize=4, lw=1.2)
    ax.axhline(0.0, color="0.4", lw=0.8)
    ax.set_xticks(range(len(effects)), list(effects))
    ax.set_xlim(-0.6, len(effects) - 0.4)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return png_bytes(fig)


def render_headroom(
    arms: Mapping[str, tuple[float, Sequence[float], float, str]], ylabel: str, title: str
) -> bytes:
    """Per arm (label -> oracle, evolved per seed, hand-coded, annotation): the oracle and the
    hand-coded organiser as bars' tops, the headroom between them shaded, each seed's evolved
    organiser a dot and their mean a bar; the annotation above the arm."""
    fig = new_figure((9.0, 4.5))
    ax = fig.subplots()
    assert isinstance(ax, Axes)
    for k, (oracle, evolved, hand, note) in enumerate(arms.values()):
        ax.fill_between([k - 0.35, k + 0.35], hand, oracle, color="C2", alpha=0.15, lw=0)
        ax.hlines(
            oracle,
            k - 0.35,
            k + 0.35,
            color="C2",
            lw=2.0,
            label="oracle" if k == 0 else "_nolegend_",
        )
        ax.hlines(
            hand, k - 0.35, k + 0.35, color="C3", lw=2.0, ls="--",
            label="re-tuned hand-coded" if k == 0 else "_nolegend_",
        )  # fmt: skip
        values = np.asarray(evolved, dtype=np.float64)
        if values.size:
            xs = k + np.linspace(-0.12, 0.12, values.size) if values.size > 1 else [k]
            ax.plot(xs, values, "o", color="C0", ms=4, alpha=0.6)
            ax.hlines(
                values.mean(), k - 0.2, k + 0.2, color="C0", lw=2.5,
                label="evolved (dots: seeds; bar: mean)" if k == 0 else "_nolegend_",
            )  # fmt: skip
        ax.annotate(note, (k, max(oracle, hand)), xytext=(0, 6), textcoords="offset points",
                    ha="center", fontsize=8)  # fmt: skip
    ax.set_xticks(range(len(arms)), list(arms), fontsize=8)
    ax.set_xlim(-0.6, len(arms) - 0.4)
    y0, y1 = ax.get_ylim()
    ax.set_ylim(min(0.0, y0), y1 * 1.12)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return png_bytes(fig)
