"""B2.1 rotate away and stop, B2.2 rotate away and recede, B2.3 grazing: exact commands."""

import numpy as np
import pytest

from core.behaviours import memory as m
from core.behaviours.avoid import grazing, rotate_away_recede, rotate_away_stop
from core.behaviours.params import BehaviourParams
from core.rng import uniform
from tests.core.behaviours.helpers import fresh_memory, packed, readings

DEFAULTS = BehaviourParams()
S = DEFAULTS.turn_speed
THRESHOLD = DEFAULTS.avoid_threshold
RECEDE = DEFAULTS.recede_threshold


@pytest.mark.parametrize(
    "sensors",
    [readings(), readings(s2=THRESHOLD * 0.99), readings(s6=0.9, s7=0.9), readings(s0=0.01)],
    ids=["nothing", "just-below-threshold", "rear-only", "faint-left"],
)
def test_rotate_away_stop_stops_when_front_clear(sensors):
    assert rotate_away_stop(sensors, packed()) == (0.0, 0.0)


@pytest.mark.parametrize("side", ["s0", "s1", "s2"])
def test_rotate_away_stop_turns_clockwise_from_an_obstacle_on_the_left(side):
    # Clockwise in place: left wheel forward, right wheel back.
    assert rotate_away_stop(readings(**{side: 0.4}), packed()) == (S, -S)


@pytest.mark.parametrize("side", ["s3", "s4", "s5"])
def test_rotate_away_stop_turns_counter_clockwise_from_an_obstacle_on_the_right(side):
    assert rotate_away_stop(readings(**{side: 0.4}), packed()) == (-S, S)


def test_rotate_away_stop_turns_away_from_the_stronger_side_at_its_speed():
    bp = packed(turn_speed=0.7)
    assert rotate_away_stop(readings(s1=0.2, s4=0.6), bp) == (-0.7, 0.7)
    assert rotate_away_stop(readings(s1=0.6, s4=0.2), bp) == (0.7, -0.7)
    # At the threshold (not below it) the robot still turns.
    assert rotate_away_stop(readings(s5=THRESHOLD), bp) == (-0.7, 0.7)


@pytest.mark.parametrize("front", ["s2", "s3"])
def test_rotate_away_recede_backs_off_from_an_obstacle_in_front(front):
    assert rotate_away_recede(readings(**{front: RECEDE}), packed()) == (-1.0, -1.0)
    assert rotate_away_recede(readings(**{front: 0.9}), packed()) == (-1.0, -1.0)


@pytest.mark.parametrize("rear", ["s6", "s7"])
def test_rotate_away_recede_runs_on_from_an_obstacle_behind(rear):
    assert rotate_away_recede(readings(**{rear: RECEDE}), packed()) == (1.0, 1.0)


def test_rotate_away_recede_otherwise_rotates_away_and_stops():
    bp = packed()
    assert rotate_away_recede(readings(), bp) == (0.0, 0.0)
    assert rotate_away_recede(readings(s0=0.5), bp) == (S, -S)  # side obstacle: rotate
    assert rotate_away_recede(readings(s2=RECEDE * 0.99), bp) == (S, -S)
    assert rotate_away_recede(readings(s7=RECEDE * 0.99), bp) == (0.0, 0.0)


def test_grazing_drives_a_slow_curve_between_bias_redraws():
    # With redraws impossible the bias stays 0: a straight, slow path.
    bp = packed(grazing_bias_change_probability=0.0)
    mem = fresh_memory()
    speed = DEFAULTS.grazing_speed
    for _ in range(20):
        assert grazing(readings(), mem, np.uint64(9), bp) == (speed, speed)
    assert mem[m.DRAWS] == 20.0  # one draw per step, used or not


def test_grazing_redraws_bias_exactly_when_the_draw_is_below_its_probability():
    p, bias_max, speed = 0.3, 0.05, DEFAULTS.grazing_speed
    bp = packed(grazing_bias_change_probability=p, grazing_bias_max=bias_max)
    key = np.uint64(0xC0FFEE)
    mem = fresh_memory()
    bias = 0.0
    for n in range(500):
        draw = uniform(key, n)
        if draw < p:
            bias = bias_max * (2.0 * draw / p - 1.0)
        left, right = grazing(readings(), mem, key, bp)
        assert left == pytest.approx(speed - bias, abs=1e-15)
        assert right == pytest.approx(speed + bias, abs=1e-15)


def test_grazing_bias_redraw_probability_and_range():
    p, bias_max = 0.02, 0.05
    bp = packed(grazing_bias_change_probability=p, grazing_bias_max=bias_max)
    mem = fresh_memory()
    n = 50_000
    biases = np.empty(n)
    for k in range(n):
        left, right = grazing(readings(), mem, np.uint64(77), bp)
        biases[k] = (right - left) / 2.0
    changes = np.count_nonzero(np.diff(biases)) + (biases[0] != 0.0)
    # Binomial(50000, 0.02): sd ~ 31 redraws.
    assert abs(changes / n - p) < 0.003
    assert np.all(np.abs(biases) <= bias_max + 1e-15)
    distinct = np.unique(biases[biases != 0.0])
    assert distinct.min() < -0.6 * bias_max and distinct.max() > 0.6 * bias_max


def test_grazing_turns_away_from_a_close_obstacle():
    bp = packed()
    fwd, turn = DEFAULTS.grazing_forward, DEFAULTS.grazing_turn
    level = DEFAULTS.grazing_threshold
    # Left obstacle: clockwise wiggle (left faster); right obstacle: counter-clockwise.
    assert grazing(readings(s1=level), fresh_memory(), np.uint64(1), bp) == (fwd + turn, fwd - turn)
    assert grazing(readings(s4=0.5), fresh_memory(), np.uint64(1), bp) == (fwd - turn, fwd + turn)
    assert fwd + turn > 0 > fwd - turn  # mainly rotation, a little forward
    # Below the threshold it ignores the obstacle.
    speed = DEFAULTS.grazing_speed
    quiet = packed(grazing_bias_change_probability=0.0)
    assert grazing(readings(s1=level * 0.99), fresh_memory(), np.uint64(1), quiet) == (
        speed,
        speed,
    )


def test_grazing_reads_only_the_front_sensors():
    bp = packed()
    rear = readings(s6=1.0, s7=1.0)
    front_only = np.zeros(6)  # the moving obstacles have six sensors
    a = grazing(rear, fresh_memory(), np.uint64(5), bp)
    b = grazing(front_only, fresh_memory(), np.uint64(5), bp)
    assert a == b
