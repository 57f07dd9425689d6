"""B1.2 in the rollout: with the cumulative clock an organiser that keeps interrupting it
still gets its turns; with the first edition's per-activation clock it never turns."""

from __future__ import annotations

import numpy as np

from core.evaluation.evaluate import replay
from tests.core.evaluation.organisers import alternating, chromosome, open_space_spec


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


def test_eq9_behaviour_time_is_zero_while_inactive_as_the_walks_own_clock_runs_on():
    """Eq. 9 and its sentence: "the behavior-time t_i increases linearly with (global) time if
    behavior i is active, and is zero otherwise", and x_i is exactly 0 when B_i is inactive.
    The organiser's variable x[B1.2] restarts at b1 + b2 at each activation (t_i = 0) and is
    0 between them, while the walk's phase (the time of its runs and turns, B1.2's own
    memory, which the paper's description of B1.2 does not tie to t_i) resumes where it
    stopped: B1.2 in pieces does what it does alone."""
    steps, b1, b2, b3 = 400, -1.0, 0.25, 2.0
    spec = open_space_spec(["B1.2", "B2.1"], steps=steps)
    genes = alternating(spec, "B1.2")
    layout_genes = {("B1.2", "b2"): b2, ("B1.2", "b3"): b3}
    genes = genes + chromosome(spec, layout_genes)  # x = b1 + b2 e^{-|b3| t} while active
    trace = replay(spec, genes, generation_seed=0)
    active = trace.active[0] == 0
    np.testing.assert_array_equal(active, np.arange(steps) % 2 == 0)
    x = trace.abstract[0, :, 0]  # x[B1.2] as the polynomial saw it, step by step
    # Each step's state is read before arbitration: x is B1.2's value on the step after one
    # of its own steps (t_i = dt), and 0 on the step after B2.1's (B1.2 inactive).
    np.testing.assert_array_equal(x[2::2], 0.0)
    np.testing.assert_allclose(x[1::2], b1 + b2 * np.exp(-b3 * 0.02), rtol=0, atol=1e-15)

    # The walk's commands over its own steps equal those of B1.2 running alone.
    alone = open_space_spec(["B1.2"], steps=steps // 2)
    solo = replay(alone, chromosome(alone, {}), generation_seed=0)
    turning = np.abs(np.diff(np.unwrap(trace.poses[0, :, 2])))[active] > 0.05
    turning_alone = np.abs(np.diff(np.unwrap(solo.poses[0, :, 2]))) > 0.05
    assert turning.any() and turning_alone.any()
    assert abs(turning.mean() - turning_alone.mean()) < 0.05  # the same share of turning
