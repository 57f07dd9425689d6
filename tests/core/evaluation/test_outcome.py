"""Each copy's ending (survived, collided with what, battery empty) is read off its replay
and told in plain words."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.evaluation.outcome import (
    CopyOutcome,
    copy_outcomes,
    nearest_fixed_thing,
    outcome_counts,
)
from core.sim.arena import default_arena
from core.spec import ExperimentSpec


def _wander_only(steps: int, battery_life_s: float) -> tuple[ExperimentSpec, np.ndarray]:
    """One behaviour, straight-line wandering, that runs every step of every copy."""
    spec = ExperimentSpec(
        organiser={"behaviours": ["B1.1"], "degree": 1},
        evaluation={"steps": steps, "copies": 3, "battery_life_s": battery_life_s},
    )
    return spec, np.zeros(genome_layout(spec.organiser).n_genes)


def test_a_copy_that_runs_to_the_last_step_survived_with_its_distance():
    spec, genes = _wander_only(steps=10, battery_life_s=20.0)
    outcomes = copy_outcomes(replay(spec, genes, 1), spec.resolved_arena())
    assert [o.ending for o in outcomes] == ["survived"] * 3
    assert outcomes[0].end_s == pytest.approx(0.2)
    assert outcomes[0].distance_m > 0.0
    assert (
        outcomes[0].describe()
        == f"survived to the end (0.2 s), {outcomes[0].distance_m:.2f} m travelled"
    )
    assert outcome_counts(outcomes) == "all 3 copies survived"


def test_a_battery_that_runs_out_is_told_with_its_time():
    spec, genes = _wander_only(steps=100, battery_life_s=0.2)
    outcomes = copy_outcomes(replay(spec, genes, 1), spec.resolved_arena())
    assert [o.ending for o in outcomes] == ["battery"] * 3
    assert outcomes[1].end_s == pytest.approx(0.2, abs=spec.evaluation.dt_s)
    assert outcomes[1].describe().startswith(f"battery ran empty at t = {outcomes[1].end_s:.2f} s")
    assert outcome_counts(outcomes) == "none of the 3 copies survived: 3 ran the battery empty"


def test_a_collision_names_what_was_hit_and_when():
    spec, genes = _wander_only(steps=3000, battery_life_s=1000.0)
    trace = replay(spec, genes, 1)
    outcomes = copy_outcomes(trace, spec.resolved_arena())
    for o in outcomes:
        assert o.ending == "collided"
        assert o.hit in {"the arena wall", "a stationary obstacle", "a moving obstacle"}
        assert o.describe().startswith(f"collided with {o.hit} at t = {o.end_s:.2f} s")
        assert o.steps == trace.result.termination_step[0, o.copy]
    unnamed = copy_outcomes(trace)
    assert {o.hit for o in unnamed} <= {"a wall or an obstacle", "a moving obstacle"}


def test_the_nearer_of_wall_and_stationary_obstacle_is_named():
    arena = default_arena()
    assert nearest_fixed_thing(arena, arena.width_m / 2, arena.height_m - 0.02) == "the arena wall"
    circle = next(o.circle for o in arena.obstacles if o.circle is not None)
    x, y = circle.center
    assert nearest_fixed_thing(arena, x + circle.radius + 0.02, y) == "a stationary obstacle"


def test_counts_say_how_many_survived_and_how_the_rest_ended():
    def outcome(ending: str) -> CopyOutcome:
        hit = "a moving obstacle" if ending == "collided" else None
        return CopyOutcome(0, ending, hit, 5.0, 250, 1.0)  # type: ignore[arg-type]

    mixed = [outcome("survived"), outcome("collided"), outcome("battery"), outcome("survived")]
    assert outcome_counts(mixed) == "2 of 4 survived: 1 collided, 1 ran the battery empty"
    assert outcome_counts([outcome("collided")]) == "none of the 1 copy survived: 1 collided"
    assert (
        outcome("collided").describe()
        == "collided with a moving obstacle at t = 5.00 s, 1.00 m travelled"
    )
