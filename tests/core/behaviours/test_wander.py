"""B1.1 straight-line wandering and B1.2 drunkard's walk."""

import math

import numpy as np
import pytest

from core.behaviours import memory as m
from core.behaviours.params import BehaviourParams
from core.behaviours.wander import drunkards_walk, straight_wander
from tests.core.behaviours.helpers import DT_S, ROBOT, fresh_memory, packed

DEFAULTS = BehaviourParams()


def test_straight_wander_sets_both_motors_to_the_wander_speed():
    assert straight_wander(packed()) == (DEFAULTS.wander_speed, DEFAULTS.wander_speed)
    assert straight_wander(packed(wander_speed=0.8)) == (0.8, 0.8)


def _walk(key: int, steps: int, bp: np.ndarray):
    """Commands and planned phase lengths over `steps` steps of behaviour time."""
    mem = fresh_memory()
    commands = []
    planned = []  # (start_s, end_s, turning) of each phase as it begins
    t = 0.0
    end = None
    for _ in range(steps):
        commands.append(drunkards_walk(t, DT_S, mem, np.uint64(key), bp))
        if mem[m.PHASE_END_S] != end:
            end = mem[m.PHASE_END_S]
            planned.append((t, end, mem[m.TURN_DIRECTION] != 0.0))
        t += DT_S  # as the rollout kernel accumulates behaviour time
    return np.array(commands), planned


def _phases(commands: np.ndarray) -> list[tuple[tuple[float, float], int]]:
    """Run-length encoding of the command sequence: ((left, right), n_steps)."""
    out = []
    for c in map(tuple, commands):
        if out and out[-1][0] == c:
            out[-1] = (c, out[-1][1] + 1)
        else:
            out.append((c, 1))
    return out


def test_drunkards_walk_runs_then_turns():
    bp = packed()
    v, s = DEFAULTS.wander_speed, DEFAULTS.turn_speed
    commands, _ = _walk(42, 10_000, bp)
    phases = _phases(commands)
    assert len(phases) > 40
    assert phases[0][0] == (v, v)  # starts with a straight run
    for k, (command, _) in enumerate(phases[:-1]):
        if k % 2 == 0:
            assert command == (v, v)
        else:
            assert command in ((-s, s), (s, -s))  # in place, either way
    turns = [c for c, _ in phases[1::2]]
    assert (-s, s) in turns and (s, -s) in turns


def test_drunkards_walk_run_durations_within_bounds():
    run_min, run_max = 0.5, 1.5
    bp = packed(drunkard_run_min_s=run_min, drunkard_run_max_s=run_max)
    commands, planned = _walk(3, 20_000, bp)
    runs = [end - start for start, end, turning in planned if not turning]
    assert len(runs) > 50
    assert min(runs) >= run_min and max(runs) <= run_max
    # Uniform on [run_min, run_max]: mean 1.0 s, sd 0.29 s / sqrt(n).
    assert np.mean(runs) == pytest.approx((run_min + run_max) / 2, abs=0.1)
    # Executed runs last the planned time, rounded up to whole steps.
    for (_, n), planned_s in zip(_phases(commands)[0:-1:2], runs, strict=False):
        assert planned_s <= n * DT_S + 1e-9 < planned_s + DT_S + 1e-9
    # Turns rotate at most half a turn at the nominal rate 2 v_turn / wheel base.
    rate = 2 * DEFAULTS.turn_speed * ROBOT.top_speed_m_s / ROBOT.wheel_base_m
    turns = [end - start for start, end, turning in planned if turning]
    assert max(turns) <= math.pi / rate + 1e-12
    assert min(turns) >= 0.0


def test_drunkards_walk_same_key_same_sequence():
    a, _ = _walk(1234, 3000, packed())
    b, _ = _walk(1234, 3000, packed())
    np.testing.assert_array_equal(a, b)


def test_drunkards_walk_different_keys_differ():
    a, _ = _walk(1234, 3000, packed())
    b, _ = _walk(1235, 3000, packed())
    assert not np.array_equal(a, b)


def test_per_activation_clock_restarts_with_a_run_when_reactivated():
    bp = packed(drunkard_clock="per_activation")
    v = DEFAULTS.wander_speed
    mem = fresh_memory()
    t = 0.0
    for _ in range(400):  # long enough to be mid-turn or mid-run
        drunkards_walk(t, DT_S, mem, np.uint64(8), bp)
        t += DT_S
    # Behaviour time 0 means just (re)activated: a fresh run.
    assert drunkards_walk(0.0, DT_S, mem, np.uint64(8), bp) == (v, v)
    assert mem[m.TURN_DIRECTION] == 0.0
    assert DEFAULTS.drunkard_run_min_s <= mem[m.PHASE_END_S] <= DEFAULTS.drunkard_run_max_s


def _activations(rng: np.random.Generator, steps: int, low_s: float, high_s: float):
    """Behaviour times of B1.2's steps when an organiser re-activates it every U(low, high) s."""
    times: list[float] = []
    while len(times) < steps:
        n = max(1, round(rng.uniform(low_s, high_s) / DT_S))
        t = 0.0
        for _ in range(n):
            times.append(t)
            t += DT_S
    return times[:steps]


def test_cumulative_clock_resumes_where_the_last_activation_stopped():
    """With the cumulative clock, B1.2's commands depend only on how long it has run in all:
    re-activated every 0.3-1 s it does exactly what it does when it runs alone."""
    bp = packed()
    alone, _ = _walk(77, 5000, bp)
    mem = fresh_memory()
    times = _activations(np.random.default_rng(0), 5000, 0.3, 1.0)
    interrupted = [drunkards_walk(t, DT_S, mem, np.uint64(77), bp) for t in times]
    np.testing.assert_array_equal(np.array(interrupted), alone)


def _turning_share(bp: np.ndarray, times: list[float], key: int = 5) -> float:
    mem = fresh_memory()
    commands = np.array([drunkards_walk(t, DT_S, mem, np.uint64(key), bp) for t in times])
    return float(np.mean(commands[:, 0] != commands[:, 1]))


def test_drunkards_walk_turns_at_a_time_scale_an_organiser_can_use():
    """Share of turning steps: a turn of |angle| ~ U(0, pi) at the nominal rate lasts
    pi/2 / rate on average, a run (min + max)/2; each phase rounds up to whole steps (+1/2)."""
    rate = 2 * DEFAULTS.turn_speed * ROBOT.top_speed_m_s / ROBOT.wheel_base_m
    turn_steps = math.pi / 2 / rate / DT_S + 0.5
    run_steps = (DEFAULTS.drunkard_run_min_s + DEFAULTS.drunkard_run_max_s) / 2 / DT_S + 0.5
    expected = turn_steps / (turn_steps + run_steps)
    steps = 100_000
    alone = [k * DT_S for k in range(steps)]
    reactivated = _activations(np.random.default_rng(1), steps, 0.3, 1.0)
    assert _turning_share(packed(), alone) == pytest.approx(expected, abs=0.01)
    assert _turning_share(packed(), reactivated) == pytest.approx(expected, abs=0.01)
    # The first edition: runs of 1-4 s restarted at every activation never reach a turn.
    first = packed(drunkard_clock="per_activation", drunkard_run_min_s=1.0, drunkard_run_max_s=4.0)
    assert _turning_share(first, alone) > 0.04
    assert _turning_share(first, reactivated) == 0.0
