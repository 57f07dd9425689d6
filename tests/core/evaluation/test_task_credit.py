"""evaluation.task_credit: own motion (second edition). The drive of eqs. (1)-(5) is linear in
its speed and integral states and in the wheel references, so a task behaviour's motion is
the free response of the state it inherited plus the forced response of its own references;
a shadow drive started at rest at each activation computes the latter, and a step earns
max(0, min(shadow, actual)) * dt of step-mean forward speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.evaluation.evaluate import evaluate, replay
from core.sim import state as s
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


def test_from_rest_the_credit_is_the_forward_path():
    spec = open_space_spec(["B1.1"], steps=200)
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


@pytest.mark.parametrize("seek_steps", [30, 60, 140])
def test_after_another_behaviours_momentum_only_the_own_forced_response_earns(seek_steps):
    steps = 200
    spec, genes = _seek_then_wander(seek_steps, steps, "own_motion")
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


def test_reversing_never_earns():
    """After B4.2's backward start (references (0, -1) at t = 0) the robot still rolls back
    when B1.1 takes over; those steps earn nothing, though the first edition counted them."""
    steps, seek_steps = 80, 25
    spec, genes = _seek_then_wander(seek_steps, steps, "own_motion")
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
    spec = open_space_spec(["B1.1", "B4.2"], steps=steps)
    genes = alternating(spec, "B1.1")
    trace = replay(spec, genes, generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], np.arange(steps) % 2)
    assert trace.result.fitness[0] == 0.0
    path = spec.evaluation.model_copy(update={"task_credit": "path"})
    old = evaluate(spec.model_copy(update={"evaluation": path}), genes[None], 0)
    net = float(np.hypot(*(trace.poses[0, -1, :2] - trace.poses[0, 0, :2])))
    assert old.fitness[0] > 0.2 and old.fitness[0] > 5 * net


def test_task_credit_is_validated_with_its_choices():
    with pytest.raises(ValueError, match="task_credit"):
        ExperimentSpec.model_validate({"evaluation": {"task_credit": "distance"}})
