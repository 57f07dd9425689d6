"""The deaths analysis: bearings, sectors, warning times and motion on constructed cases; a
constructed kill read back from a trace; traced validation episodes equal to the untraced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.evaluation.evaluate import EvaluationResult, Trace
from core.evaluation.organiser import genome_layout
from core.evaluation.outcome import nearest_fixed_thing
from core.sim.arena import default_arena
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from core.study.deaths import (
    bearing_deg,
    death_of,
    motion,
    nearest_fixed_point,
    sector,
    trace_lives,
    warning,
)
from core.study.validation import validate

DT = 0.02
HALF_BASE = 0.026
SPEC = ExperimentSpec(evaluation={"copies": 3, "steps": 400, "battery_life_s": 4.0})


@pytest.mark.parametrize(
    ("heading_deg", "point", "expected"),
    [
        (0.0, (1.0, 0.0), 0.0),
        (0.0, (0.0, 1.0), 90.0),
        (0.0, (-1.0, 0.0), 180.0),
        (0.0, (0.0, -1.0), -90.0),
        (90.0, (1.0, 0.0), -90.0),
        (-170.0, (-1.0, -0.1), -10.0 + math.degrees(math.atan(0.1))),  # across -180
    ],
)
def test_bearing_is_relative_to_the_heading_and_positive_to_the_left(
    heading_deg: float, point: tuple[float, float], expected: float
) -> None:
    got = bearing_deg(0.0, 0.0, math.radians(heading_deg), *point)
    assert got == pytest.approx(expected)
    assert -180.0 < got <= 180.0


@pytest.mark.parametrize(
    ("bearing", "expected"),
    [
        (0.0, "front"),
        (45.0, "front"),
        (-45.0, "front"),
        (45.5, "left"),
        (135.0, "left"),
        (135.5, "rear"),
        (180.0, "rear"),
        (-135.0, "right"),
        (-135.5, "rear"),
        (-60.0, "right"),
    ],
)
def test_sectors_split_the_circle_at_45_and_135_degrees(bearing: float, expected: str) -> None:
    assert sector(bearing) == expected


def _readings(*rows_above_zero: int, n: int = 30) -> np.ndarray:
    readings = np.zeros((n, 8))
    for row in rows_above_zero:
        readings[row, row % 8] = 0.3
    return readings


def test_warning_time_is_the_unbroken_run_of_readings_up_to_the_kill() -> None:
    assert warning(_readings(-3, -2, -1), DT) == (pytest.approx(3 * DT), True)
    assert warning(_readings(5, -3, -2, -1), DT) == (pytest.approx(3 * DT), True)
    assert warning(_readings(*range(30)), DT) == (pytest.approx(30 * DT), True)


def test_no_reading_before_the_kill_is_no_warning() -> None:
    assert warning(_readings(), DT) == (0.0, False)
    assert warning(np.zeros((0, 8)), DT) == (0.0, False)


def test_warned_looks_only_at_the_window_before_the_kill() -> None:
    # a reading 5 steps (0.1 s) before, then quiet: warned, but no warning run at the kill
    assert warning(_readings(-5), DT) == (0.0, True)
    # readings 12-15 steps (0.24-0.3 s) before: outside the 0.2 s window
    assert warning(_readings(-15, -14, -13, -12), DT) == (0.0, False)
    assert warning(_readings(-10), DT) == (0.0, True)  # exactly 0.2 s before
    assert warning(_readings(-11), DT) == (0.0, False)


@pytest.mark.parametrize(
    ("after", "expected"),
    [
        ((0.0, 0.0, 0.0), "stopped"),
        ((0.00005, 0.0, 0.0), "stopped"),  # 2.5 mm/s
        ((0.0, 0.0, 0.05), "turning"),  # on the spot
        ((0.001, 0.0, 0.2), "turning"),  # rims 5 cm/s and 26 cm/s, opposite ways
        ((0.004, 0.0, 0.0), "forward"),
        ((-0.004, 0.0, 0.0), "backward"),
        ((0.004 * math.cos(0.05), 0.004 * math.sin(0.05), 0.1), "forward"),  # an arc
    ],
)
def test_motion_over_the_last_step(after: tuple[float, float, float], expected: str) -> None:
    assert motion(np.zeros(3), np.array(after), DT, HALF_BASE) == expected


def test_motion_reads_the_heading_wrapped_across_minus_pi() -> None:
    before = np.array([0.0, 0.0, math.pi - 0.01])
    after = np.array([-0.004, 0.0, -math.pi + 0.01])
    assert motion(before, after, DT, HALF_BASE) == "forward"


def test_nearest_fixed_point_names_walls_and_stationary_obstacles() -> None:
    arena = default_arena()
    kind, px, py = nearest_fixed_point(arena, 0.03, 0.3)
    assert kind == "wall" and (px, py) == pytest.approx((0.0, 0.3))
    kind, px, py = nearest_fixed_point(arena, 0.8 + 0.07, 0.28)  # beside the pillar r = 0.06
    assert kind == "stationary" and (px, py) == pytest.approx((0.86, 0.28))
    kind, px, py = nearest_fixed_point(arena, 0.5, 0.42)  # above the box 0.44-0.56 x 0.22-0.4
    assert kind == "stationary" and (px, py) == pytest.approx((0.5, 0.4))


def test_nearest_fixed_point_agrees_with_the_outcome_reports_wording() -> None:
    arena = default_arena()
    words = {"wall": "the arena wall", "stationary": "a stationary obstacle"}
    for x, y in np.random.default_rng(1).uniform(0.02, 0.98, size=(300, 2)):
        assert words[nearest_fixed_point(arena, x, y)[0]] == nearest_fixed_thing(arena, x, y)


def _constructed_trace(code: int, step: int, pose: tuple[float, float, float]) -> Trace:
    """One copy that ends at `step` with pose `pose`, a moving obstacle 5 cm to its left,
    sensors above 0 on the last two steps, moving forward in behaviour 0 (B1.1)."""
    steps = 10
    poses = np.zeros((1, steps + 1, 3))
    x, y, h = pose
    poses[0, : step + 1] = [x - 0.003 * math.cos(h), y - 0.003 * math.sin(h), h]
    poses[0, step] = pose
    sensors = np.zeros((1, steps, 8))
    sensors[0, step - 2 : step, 0] = 0.2
    movers = np.zeros((steps + 1, 2, 3))
    movers[:, 0] = [0.9, 0.9, 0.0]
    movers[step, 1] = [x - 0.05 * math.sin(h), y + 0.05 * math.cos(h), 0.0]
    active = np.full((1, steps), -1)
    active[0, :step] = 0
    result = EvaluationResult(
        fitness=np.zeros(1),
        copy_fitness=np.zeros((1, 1)),
        termination=np.array([[code]], dtype=np.int8),
        termination_step=np.array([[step]]),
        behaviour_share=np.ones((1, 4)) / 4,
        behaviours=("B1.1", "B2.1", "B3.1", "B4.1"),
    )
    return Trace(
        result=result,
        poses=poses,
        active=active,
        utilities=np.zeros((1, steps, 4)),
        abstract=np.zeros((1, steps, 3)),
        battery=np.ones((1, steps + 1)),
        sensors=sensors,
        moving_obstacles=movers,
        dt_s=DT,
    )


def test_a_constructed_kill_by_a_moving_obstacle_on_the_left_is_read_back() -> None:
    trace = _constructed_trace(COLLIDED_MOVING_OBSTACLE, 6, (0.5, 0.5, math.radians(30.0)))
    death = death_of(SPEC, trace, episode=2, copy=0)
    assert death is not None
    assert (death.episode, death.copy, death.step) == (2, 0, 6)
    assert death.time_s == pytest.approx(6 * DT)
    assert (death.cause, death.sector, death.behaviour, death.motion) == (
        "moving",
        "left",
        "B1.1",
        "forward",
    )
    assert death.bearing_deg == pytest.approx(90.0)
    assert (death.warning_s, death.warned) == (pytest.approx(2 * DT), True)


def test_a_constructed_kill_by_the_wall_ahead_and_an_empty_battery_are_read_back() -> None:
    wall = death_of(
        SPEC, _constructed_trace(COLLIDED_WALL_OR_OBSTACLE, 4, (0.02, 0.3, math.pi)), 0, 0
    )
    assert wall is not None and (wall.cause, wall.sector) == ("wall", "front")
    assert wall.bearing_deg == pytest.approx(0.0, abs=1e-9)
    battery = death_of(SPEC, _constructed_trace(BATTERY_DEPLETED, 4, (0.5, 0.5, 0.0)), 0, 0)
    assert battery is not None and battery.cause == "battery"
    assert battery.sector is None and battery.warned is None


@pytest.mark.parametrize("start_poses", ["arena", "drawn"])
def test_traced_episodes_equal_the_untraced_validation_bit_for_bit(start_poses: str) -> None:
    spec = SPEC.model_copy(
        update={"evaluation": SPEC.evaluation.model_copy(update={"start_poses": start_poses})}
    )
    layout = genome_layout(spec.organiser)
    genes = np.stack(
        [
            hand_coded_chromosome(layout),
            np.random.default_rng(4).uniform(-1, 1, size=layout.n_genes),
        ]
    )
    seeds = [101, 202, 303]
    untraced = validate(spec, genes, seeds)
    for b in range(2):
        lives = trace_lives(spec, genes[b], seeds)
        np.testing.assert_array_equal(lives.copy_fitness, untraced.copy_fitness[b])
        np.testing.assert_array_equal(lives.termination, untraced.termination[b])
        ended = untraced.termination[b].ravel() != 0
        np.testing.assert_array_equal(lives.died, ended)
        assert len(lives.deaths) == int(ended.sum())
        assert (lives.time_s[~lives.died] == spec.evaluation.steps * spec.evaluation.dt_s).all()
        for death in lives.deaths:
            assert death.time_s == lives.time_s[death.episode * 3 + death.copy]
