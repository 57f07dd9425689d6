"""The study report's figures: small multiples on shared axes, strip plots with every seed,
and a timeline zoomed into its busiest seconds."""

from __future__ import annotations

import numpy as np

from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.render.study import render_small_multiples, render_strips
from core.render.timeline import busiest_window, timeline_figure
from core.spec import ExperimentSpec
from core.study.analysis import band

PNG = b"\x89PNG\r\n\x1a\n"


def test_small_multiples_and_strips_render() -> None:
    rng = np.random.default_rng(0)
    curves = {"best": band([rng.random(20).cumsum() for _ in range(3)])}
    png = render_small_multiples({f"{k:04d}": curves for k in range(16)}, title="16")
    assert png.startswith(PNG) and len(png) > 10_000
    strips = render_strips(
        {"a": [1.0, 2.0, 3.0], "b": [4.0]},
        {"a": (2.0, 1.2, 2.8), "b": (4.0, float("nan"), float("nan"))},
        {"a": 2.5, "b": 3.0},
        ylabel="m",
        title="validation",
    )
    assert strips.startswith(PNG)


def test_busiest_window_holds_the_most_switches() -> None:
    spec = ExperimentSpec(
        organiser={"behaviours": ["B1.1", "B2.1", "B3.1", "B4.1"]},
        evaluation={"steps": 400, "copies": 1},
    )
    layout = genome_layout(spec.organiser)
    genes = np.random.default_rng(3).uniform(-1.0, 1.0, layout.n_genes)
    trace = replay(spec, genes, generation_seed=2)
    dt = trace.dt_s
    start, stop = busiest_window(trace, 0, 1.0)
    assert stop - start == np.float64(round(1.0 / dt) * dt)
    active = trace.active[0][trace.active[0] >= 0]
    switches = np.concatenate([[0], np.diff(active) != 0])
    steps = round(1.0 / dt)
    inside = switches[round(start / dt) : round(start / dt) + steps].sum()
    assert all(inside >= switches[k : k + steps].sum() for k in range(len(switches) - steps + 1))
    fig = timeline_figure(trace, 0, layout.utility_behaviours, window_s=(start, stop))
    assert fig.axes[2].get_xlim() == (start, stop)
    assert fig.axes[2].get_xlabel() == f"time (s): {start:.1f}-{stop:.1f} s of the evaluation"
