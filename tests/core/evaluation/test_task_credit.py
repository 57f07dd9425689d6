"""evaluation.task_credit: own motion. The drive of eqs. (1)-(5) is linear in its speed and
integral states and in the wheel references, so the robot's motion is the sum of the responses
to each behaviour's references. A shadow drive computes the task behaviours' part, and a task
step earns max(0, min(shadow, actual)) * dt of step-mean forward speed. Second edition
(`own_motion`): the shadow restarts at rest at each task activation. Third edition
(`own_motion_carried`): it runs on through other behaviours' steps as the free response under
zero references, so the task behaviours' own momentum is still theirs when they resume."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.evaluation.evaluate import evaluate, replay
from core.sim import state as s
from core.sim.arena import Arena
from core.sim.drive import drive_step
from core.sim.world import World
from core.spec import ExperimentSpec
from tests.core.evaluation.organisers import OPEN_SPACE, alternating, chromosome, open_space_spec

DT_S = 0.02
DRAIN = DT_S / 20.0
WANDER = BehaviourParams().wander_speed
SEEK = BehaviourParams()
DV = World.build(arena=OPEN_SPACE).drive


def _seek_refs(t_s: float) -> tuple[float, float]:
    """B4.2's references, paper Sect. IV-d: {sin(c_s1 t), -cos(c_s2 t)}."""
    return math.sin(SEEK.seek_c1_rad_s * t_s), -math.cos(SEEK.seek_c2_rad_s * t_s)


def _seek_then_wander(seek_steps: int, steps: int, task_credit: str):
    """B4.2 for seek_steps steps (while E > its threshold), then B1.1 (the zero utility)."""
    spec = open_space_spec(["B1.1", "B4.2"], steps=steps, task_credit=task_credit)
    spec = spec.model_copy(
        update={"organiser": spec.organiser.model_copy(update={"zero_utility": "B1.1"})}
    )
    threshold = 1.0 - (seek_steps - 0.5) * DRAIN
    genes = chromosome(spec, {("B4.2", "1"): -threshold, ("B4.2", "E"): 1.0})
    return spec, genes


def _mean_speeds(schedule: list[tuple[float, float]], start: np.ndarray | None = None):
    """Step-mean forward speeds (m/s) of the drive under these references, from rest or from
    a given state row; and the final state."""
    state = np.zeros((1, s.N_COLUMNS)) if start is None else start.copy()
    speeds = [drive_step(state, 0, left, right, DV) for left, right in schedule]
    return np.array(speeds), state


def _from_rest_path(steps: int) -> float:
    speeds, _ = _mean_speeds([(WANDER, WANDER)] * steps)
    return float(np.sum(np.abs(speeds)) * DT_S)


@pytest.mark.parametrize("credit", ["own_motion", "own_motion_carried"])
def test_from_rest_the_credit_is_the_forward_path(credit):
    spec = open_space_spec(["B1.1"], steps=200, task_credit=credit)
    genes = chromosome(spec, {})  # its only behaviour runs every step
    own = replay(spec, genes, generation_seed=0)
    path = evaluate(
        spec.model_copy(
            update={"evaluation": spec.evaluation.model_copy(update={"task_credit": "path"})}
        ),
        genes[None],
        0,
    )
    assert own.result.fitness[0] == path.fitness[0]  # bit for bit: shadow == actual
    # A straight run from rest: the path is the displacement.
    displacement = float(np.hypot(*(own.poses[0, -1, :2] - own.poses[0, 0, :2])))
    assert own.result.fitness[0] == pytest.approx(displacement, abs=1e-12)
    assert own.result.fitness[0] == pytest.approx(_from_rest_path(200), abs=1e-15)


@pytest.mark.parametrize("credit", ["own_motion", "own_motion_carried"])
@pytest.mark.parametrize("seek_steps", [30, 60, 140])
def test_after_another_behaviours_momentum_only_the_own_forced_response_earns(seek_steps, credit):
    """Before the first task step the task behaviours' response is at rest, so carrying it
    changes nothing: both credits earn the forced response of B1.1's references alone."""
    steps = 200
    spec, genes = _seek_then_wander(seek_steps, steps, credit)
    trace = replay(spec, genes, generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], (np.arange(steps) < seek_steps).astype(int))

    # Independently, from the drive alone: the inherited state, the actual and the forced motion.
    seek = [_seek_refs(k * DT_S) for k in range(seek_steps)]
    _, inherited = _mean_speeds(seek)
    wander = [(WANDER, WANDER)] * (steps - seek_steps)
    actual, _ = _mean_speeds(wander, start=inherited)
    forced, _ = _mean_speeds(wander)
    free, _ = _mean_speeds([(0.0, 0.0)] * len(wander), start=inherited)
    np.testing.assert_allclose(actual, forced + free, atol=1e-12)  # linearity

    expected = float(np.sum(np.maximum(0.0, np.minimum(forced, actual))) * DT_S)
    assert trace.result.fitness[0] == pytest.approx(expected, abs=1e-12)
    assert trace.result.fitness[0] <= _from_rest_path(len(wander)) + 1e-12  # no momentum
    assert trace.result.fitness[0] <= float(np.sum(np.maximum(0.0, actual)) * DT_S) + 1e-12

    path_spec, _ = _seek_then_wander(seek_steps, steps, "path")
    old = evaluate(path_spec, genes[None], 0).fitness[0]
    assert old == pytest.approx(float(np.sum(np.abs(actual)) * DT_S), abs=1e-12)


@pytest.mark.parametrize("credit", ["own_motion", "own_motion_carried"])
def test_reversing_never_earns(credit):
    """After B4.2's backward start (references (0, -1) at t = 0) the robot still rolls back
    when B1.1 takes over; those steps earn nothing, though the first edition counted them."""
    steps, seek_steps = 80, 25
    spec, genes = _seek_then_wander(seek_steps, steps, credit)
    seek = [_seek_refs(k * DT_S) for k in range(seek_steps)]
    _, inherited = _mean_speeds(seek)
    actual, _ = _mean_speeds([(WANDER, WANDER)] * (steps - seek_steps), start=inherited)
    assert inherited[0, s.SPEED] < -0.05 and actual[0] < 0.0  # it does roll back
    backwards = actual < 0.0
    own = evaluate(spec, genes[None], 0).fitness[0]
    forward_only = float(np.sum(np.where(backwards, 0.0, actual)) * DT_S)
    assert own <= forward_only + 1e-12
    path_spec, _ = _seek_then_wander(seek_steps, steps, "path")
    old = evaluate(path_spec, genes[None], 0).fitness[0]
    assert old - own >= float(np.sum(-actual[backwards]) * DT_S) - 1e-12


def test_alternating_wander_with_another_mover_earns_nothing():
    """The first edition's exploit: B1.1 one step in two after B4.2. Each B1.1 step starts its
    shadow at rest, and the first step from rest moves nothing (eq. 4: u = k_p w + k_I I = 0
    with w = I = 0), so own motion earns exactly 0; the path credited B4.2's momentum."""
    steps = 300
    spec = open_space_spec(["B1.1", "B4.2"], steps=steps, task_credit="own_motion")
    genes = alternating(spec, "B1.1")
    trace = replay(spec, genes, generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], np.arange(steps) % 2)
    assert trace.result.fitness[0] == 0.0
    path = spec.evaluation.model_copy(update={"task_credit": "path"})
    old = evaluate(spec.model_copy(update={"evaluation": path}), genes[None], 0)
    net = float(np.hypot(*(trace.poses[0, -1, :2] - trace.poses[0, 0, :2])))
    assert old.fitness[0] > 0.2 and old.fitness[0] > 5 * net


# A long corridor: 7 m of straight travel before the far wall.
CORRIDOR = Arena(width_m=8.0, height_m=1.0, robot_starts=((0.3, 0.5, 0.0),))
WANDER_STEPS, CHARGE_STEPS = 34, 1  # the pattern: B1.1 x 34 steps, B3.1 x 1, repeated


def _wander_and_charge(credit: str, steps: int = 700):
    """U[B1.1] = 0.5 + x, x = -0.6 + 0.1 e^0.67 e^-t while B1.1 runs (eq. 9): B1.1 for 34
    steps (x crosses -0.5 between 33 and 34 steps of behaviour time), then B3.1 (the zero
    utility) for one step, which sets x to 0 and hands back to B1.1."""
    spec = ExperimentSpec(
        organiser={"behaviours": ["B1.1", "B3.1"], "degree": 1},
        evaluation={"copies": 1, "steps": steps, "battery_life_s": 20.0, "task_credit": credit},
        arena=CORRIDOR,
    )
    genes = chromosome(
        spec,
        {
            ("B1.1", "1"): 0.5,
            ("B1.1", "x[B1.1]"): 1.0,
            ("B1.1", "b1"): -0.6,
            ("B1.1", "b2"): 0.1 * math.exp(0.67),
            ("B1.1", "b3"): 1.0,
        },
    )
    return spec, genes


def _shadow_and_actual(active: np.ndarray, task_refs, other_refs):
    """Step-mean forward speeds from the drive alone: the robot under every step's references,
    the task behaviours' response (their references, zero on other steps) and the others'
    (their references, zero on task steps). active[t] is True on task steps."""
    schedule = [task_refs(t) if task else other_refs(t) for t, task in enumerate(active)]
    actual, _ = _mean_speeds(schedule)
    shadow, _ = _mean_speeds([task_refs(t) if a else (0.0, 0.0) for t, a in enumerate(active)])
    other, _ = _mean_speeds([(0.0, 0.0) if a else other_refs(t) for t, a in enumerate(active)])
    np.testing.assert_allclose(actual, shadow + other, atol=1e-12)  # linearity
    return shadow, actual


def test_carried_credit_earns_the_forward_travel_of_34_wander_steps_and_1_charge_step():
    steps = 700
    spec, genes = _wander_and_charge("own_motion_carried", steps)
    trace = replay(spec, genes, generation_seed=0)
    pattern = np.arange(steps) % (WANDER_STEPS + CHARGE_STEPS) < WANDER_STEPS
    np.testing.assert_array_equal(trace.active[0], np.where(pattern, 0, 1))
    assert trace.result.termination[0, 0] == 0  # it ran the whole evaluation

    shadow, actual = _shadow_and_actual(pattern, lambda t: (WANDER, WANDER), lambda t: (0, 0))
    # B3.1's references are zero, so they move nothing: the task's response is the motion.
    np.testing.assert_array_equal(shadow, actual)
    expected = float(np.sum(np.maximum(0.0, actual[pattern])) * DT_S)
    assert trace.result.fitness[0] == pytest.approx(expected, abs=1e-12)
    forward = float(trace.poses[0, -1, 0] - trace.poses[0, 0, 0])
    coasting = float(np.sum(actual[~pattern]) * DT_S)  # the B3.1 steps' own travel
    assert trace.result.fitness[0] == pytest.approx(forward - coasting, abs=1e-9)

    # The second edition restarted the shadow at rest each time and under-credited the travel.
    second, _ = _wander_and_charge("own_motion", steps)
    restarted = evaluate(second, genes[None], 0).fitness[0]
    np.testing.assert_array_equal(replay(second, genes, 0).poses, trace.poses)  # same motion
    assert restarted < trace.result.fitness[0] - 0.05 * forward


@pytest.mark.parametrize(
    ("mover", "refs"),
    [
        ("B4.2", lambda t: _seek_refs(0.0)),  # each one-step activation starts at t_i = 0
        ("B4.1", lambda t: (SEEK.scout_speed, -SEEK.scout_speed)),
        ("B2.2", lambda t: (0.0, 0.0)),  # nothing seen in open space: B2.1's stop
    ],
)
def test_carried_credit_alternating_wander_with_another_mover_earns_only_its_own_motion(
    mover, refs
):
    """B1.1 one step in two with another behaviour: the credit is the forward motion B1.1's
    own references cause (their response, carried through the other's steps) where the
    robot makes it; the other behaviour's momentum is never credited."""
    steps = 300
    spec = open_space_spec(["B1.1", mover], steps=steps, task_credit="own_motion_carried")
    genes = alternating(spec, "B1.1")
    trace = replay(spec, genes, generation_seed=0)
    task = np.arange(steps) % 2 == 0  # B1.1 first: the other's U = 0 ties, B1.1 listed first
    np.testing.assert_array_equal(trace.active[0] == 0, task)

    shadow, actual = _shadow_and_actual(task, lambda t: (WANDER, WANDER), refs)
    own = np.maximum(0.0, np.minimum(shadow, actual))[task]
    assert trace.result.fitness[0] == pytest.approx(float(np.sum(own) * DT_S), abs=1e-12)
    caused = float(np.sum(np.maximum(0.0, shadow[task])) * DT_S)  # by B1.1's references
    assert trace.result.fitness[0] <= caused + 1e-12
    assert trace.result.fitness[0] <= float(np.sum(np.maximum(0.0, actual[task])) * DT_S) + 1e-12
    assert trace.result.fitness[0] > 0.0  # B1.1's references do move the robot


def test_task_credit_is_validated_with_its_choices():
    with pytest.raises(ValueError, match="task_credit"):
        ExperimentSpec.model_validate({"evaluation": {"task_credit": "distance"}})
