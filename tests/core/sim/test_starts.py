"""Start poses drawn per episode (`evaluation.start_poses: drawn`) and the held-out arena."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.evaluate import evaluate, replay, start_poses
from core.evaluation.organiser import genome_layout
from core.sim.arena import (
    Arena,
    _clearance,
    arena_segments_and_circles,
    builtin_arena,
    default_arena,
    held_out_arena,
)
from core.sim.starts import DRAWN_CLEARANCE_M, DRAWN_MOVER_CLEARANCE_M, draw_start_poses
from core.spec import ExperimentSpec
from core.study.plan import BUDGETS, spec_digest, study_plan

SPEC = ExperimentSpec(evaluation={"copies": 3, "steps": 200, "battery_life_s": 4.0})
DRAWN = SPEC.model_copy(
    update={"evaluation": SPEC.evaluation.model_copy(update={"start_poses": "drawn"})}
)


def _chromosomes(n: int) -> np.ndarray:
    layout = genome_layout(SPEC.organiser)
    return np.random.default_rng(3).uniform(-1.0, 1.0, size=(n, layout.n_genes))


def test_drawn_start_poses_are_a_pure_function_of_arena_seed_and_count() -> None:
    arena = default_arena()
    a = draw_start_poses(arena, 17, 5)
    np.testing.assert_array_equal(a, draw_start_poses(arena, 17, 5))
    np.testing.assert_array_equal(a[:3], draw_start_poses(arena, 17, 3))
    assert not np.array_equal(a, draw_start_poses(arena, 18, 5))


@pytest.mark.parametrize("arena", [default_arena(), held_out_arena()], ids=lambda a: a.name)
def test_drawn_start_poses_keep_clear_of_walls_obstacles_and_moving_obstacles(
    arena: Arena,
) -> None:
    segments, circles = arena_segments_and_circles(arena)
    movers = np.array(arena.moving_obstacle_starts)[:, :2]
    for seed in range(40):
        poses = draw_start_poses(arena, seed, 8)
        for x, y, heading in poses:
            assert not any(o.contains(x, y) for o in arena.obstacles)
            # the arena validator's own (scalar) clearance, not the vectorised one drawn with
            assert _clearance(x, y, segments, circles) >= DRAWN_CLEARANCE_M
            assert -np.pi <= heading < np.pi
        gap = np.hypot(
            poses[:, None, 0] - movers[None, :, 0], poses[:, None, 1] - movers[None, :, 1]
        )
        assert (gap >= DRAWN_MOVER_CLEARANCE_M).all()


def test_an_arena_without_room_is_refused_with_what_to_do() -> None:
    tiny = Arena(width_m=0.21, height_m=0.21, robot_starts=((0.105, 0.105, 0.0),))
    segments, circles = arena_segments_and_circles(tiny)
    with pytest.raises(ValueError, match="start_poses: arena"):
        draw_start_poses(
            tiny.model_copy(update={"moving_obstacle_starts": ((0.1, 0.1, 0.0),)}), 1, 3
        )
    assert len(segments) == 4 and len(circles) == 0


def test_default_start_poses_are_the_arenas_and_evaluate_as_before() -> None:
    assert SPEC.evaluation.start_poses == "arena"
    assert start_poses(SPEC, 5) is start_poses(SPEC, 6)
    np.testing.assert_array_equal(
        start_poses(SPEC, 5),
        np.array([[x, y, np.radians(h)] for x, y, h in default_arena().robot_starts]),
    )


def test_drawn_start_poses_change_per_episode_and_the_trace_starts_there() -> None:
    a, b = start_poses(DRAWN, 5), start_poses(DRAWN, 6)
    assert a.shape == (3, 3) and not np.array_equal(a, b)
    trace = replay(DRAWN, _chromosomes(1)[0], 5)
    np.testing.assert_array_equal(trace.poses[:, 0, :2], a[:, :2])


def test_drawn_start_poses_evaluate_deterministically_and_replay_exactly() -> None:
    genes = _chromosomes(3)
    first = evaluate(DRAWN, genes, 9)
    again = evaluate(DRAWN, genes[::-1], 9)
    np.testing.assert_array_equal(first.copy_fitness, again.copy_fitness[::-1])
    for b in range(3):
        trace = replay(DRAWN, genes[b], 9)
        np.testing.assert_array_equal(trace.result.copy_fitness[0], first.copy_fitness[b])
    assert not np.array_equal(first.copy_fitness, evaluate(SPEC, genes, 9).copy_fitness)


def test_drawn_start_poses_allow_more_copies_than_the_arena_has_starts() -> None:
    spec = ExperimentSpec(evaluation={"copies": 12, "steps": 10, "start_poses": "drawn"})
    assert start_poses(spec, 1).shape == (12, 3)
    with pytest.raises(ValueError, match="robot start"):
        ExperimentSpec(evaluation={"copies": 12, "steps": 10})


def test_the_default_start_poses_leave_every_spec_dump_and_study_digest_as_before() -> None:
    run = study_plan(BUDGETS["reduced"])[0]
    assert "start_poses" not in run.spec.model_dump(mode="json")["evaluation"]
    drawn = run.spec.model_copy(
        update={"evaluation": run.spec.evaluation.model_copy(update={"start_poses": "drawn"})}
    )
    assert drawn.model_dump(mode="json")["evaluation"]["start_poses"] == "drawn"
    assert spec_digest(drawn) != spec_digest(run.spec)
    again = ExperimentSpec.model_validate(drawn.model_dump(mode="json"))
    assert again == drawn and again.evaluation.start_poses == "drawn"


def test_the_held_out_arena_is_a_built_in_arena_unlike_the_default_and_used_by_no_study_run() -> (
    None
):
    held, default = held_out_arena(), default_arena()
    assert builtin_arena("held_out") is held
    assert (held.width_m, held.height_m) == (default.width_m, default.height_m)
    assert len(held.robot_starts) == len(default.robot_starts)
    assert len(held.moving_obstacle_starts) == len(default.moving_obstacle_starts)
    assert set(held.obstacles).isdisjoint(default.obstacles)
    for budget in BUDGETS.values():
        assert all(run.spec.arena is None for run in study_plan(budget))
    with pytest.raises(ValueError, match="choose one of"):
        builtin_arena("nope")
