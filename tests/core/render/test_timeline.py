"""The timeline draws a copy only while its robot ran, and colours each behaviour's abstract
variable with that behaviour's legend colour."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_hex

from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.evaluation.outcome import copy_outcomes
from core.render.colours import BEHAVIOUR_COLOURS, behaviour_label
from core.render.timeline import END_MARKER_GID, timeline_figure
from core.spec import ExperimentSpec


def _random_replay(spec: ExperimentSpec, seed: int = 7):
    genes = np.random.default_rng(seed).uniform(-1.0, 1.0, genome_layout(spec.organiser).n_genes)
    return replay(spec, genes, generation_seed=3)


@pytest.fixture(scope="module")
def short_lived():
    """Two behaviours, neither charging, a 0.3 s battery in a 2 s evaluation: every copy ends
    early (battery or collision)."""
    spec = ExperimentSpec(
        organiser={"behaviours": ["B1.1", "B2.1"]},
        evaluation={"steps": 100, "copies": 3, "battery_life_s": 0.3},
    )
    return spec, _random_replay(spec)


def test_nothing_is_drawn_after_a_copy_ended(short_lived):
    spec, trace = short_lived
    layout = genome_layout(spec.organiser)
    total_s = spec.evaluation.steps * spec.evaluation.dt_s
    for outcome in copy_outcomes(trace, spec.resolved_arena()):
        assert outcome.ending != "survived" and outcome.end_s < total_s
        fig = timeline_figure(trace, outcome.copy, layout.utility_behaviours)
        markers = 0
        for ax in fig.axes:
            for line in ax.get_lines():
                x = np.asarray(line.get_xdata(), dtype=float)
                if line.get_gid() == END_MARKER_GID:
                    markers += 1
                    assert np.allclose(x, outcome.end_s)
                elif len(x):
                    assert x.max() <= outcome.end_s + 1e-9, line.get_label()
            for collection in ax.collections:
                if isinstance(collection, PolyCollection):  # the active-behaviour bands
                    for path in collection.get_paths():
                        assert path.vertices[:, 0].max() <= outcome.end_s + 1e-9
        assert markers == 3  # one per panel
        # The axis still spans the whole evaluation, so the greyed rest shows how early it was.
        assert fig.axes[0].get_xlim() == pytest.approx((0.0, total_s))
        title = fig.axes[0].get_title()
        assert title == f"copy {outcome.copy}: {outcome.describe()}"


def test_abstract_variables_use_their_behaviours_legend_colours():
    spec = ExperimentSpec(evaluation={"steps": 50, "copies": 1})
    layout = genome_layout(spec.organiser)
    assert layout.utility_behaviours == ("B1.1", "B2.1", "B4.1")  # B3.1 is the zero utility
    fig = timeline_figure(_random_replay(spec), 0, layout.utility_behaviours)
    lines = [line for ax in fig.axes for line in ax.get_lines()]
    colour_of = {line.get_label(): to_hex(line.get_color()) for line in lines}
    for code in layout.utility_behaviours:
        assert colour_of[f"x[{code}]"] == BEHAVIOUR_COLOURS[code]
        assert colour_of[f"x[{code}]"] == colour_of[behaviour_label(code)]
    legend_entries = {
        text.get_text(): to_hex(handle.get_color())
        for legend in fig.legends
        for text, handle in zip(legend.get_texts(), legend.legend_handles, strict=True)
        if text.get_text().startswith(("x[", "B"))
    }
    for code in layout.utility_behaviours:
        assert legend_entries[f"x[{code}]"] == legend_entries[behaviour_label(code)]
