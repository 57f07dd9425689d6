"""B1.2 in the rollout: with the cumulative clock an organiser that keeps interrupting it
still gets its turns; with the first edition's per-activation clock it never turns."""

from __future__ import annotations

import numpy as np

from core.evaluation.evaluate import replay
from tests.core.evaluation.organisers import alternating, open_space_spec


def _headings(clock: str, steps: int = 600) -> np.ndarray:
    """B1.2 one step in two (the other: B2.1, which stops in open space)."""
    spec = open_space_spec(["B1.2", "B2.1"], steps=steps)
    spec = spec.model_copy(
        update={"behaviour": spec.behaviour.model_copy(update={"drunkard_clock": clock})}
    )
    trace = replay(spec, alternating(spec, "B1.2"), generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], np.arange(steps) % 2)
    return np.unwrap(trace.poses[0, :, 2])


def test_interrupted_drunkards_walk_turns_with_the_cumulative_clock():
    headings = _headings("cumulative")
    # 300 steps (6 s) of B1.2 time hold several runs of 0.5-2 s, each followed by a turn
    # of U(0, pi) rad: pi/2 on average.
    assert np.sum(np.abs(np.diff(headings))) > 2.0  # radians turned in all


def test_interrupted_drunkards_walk_never_turns_per_activation():
    headings = _headings("per_activation")
    assert np.all(headings == 0.0)  # every activation begins a straight run
