"""evaluation.charging: at rest (second edition) a charging behaviour gains energy only on
steps the robot is at rest, and a robot still coasting drains as eq. (7) says."""

from __future__ import annotations

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.evaluation.evaluate import replay
from core.sim import state as s
from core.sim.drive import REST_RIM_SPEED_M_S
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from tests.core.evaluation.organisers import OPEN_SPACE, alternating, chromosome, open_space_spec

DT_S = 0.02
DRAIN = DT_S / 20.0  # per step: eq. (7) with T_B = 20 s
C_E = BehaviourParams().charge_exponential_rate_per_s
C_D = BehaviourParams().charge_linear_rate_per_s
DELAY = BehaviourParams().charge_delay_steps


def _wander_then_charge(charger: str, charging: str, wander_steps: int = 150):
    """B1.1 for about wander_steps steps (while E > 1 - wander_steps * drain), then the
    charger until E > 0.999: U[B1.1] = E - 0.999 + x, x = b1 = 0.999 - threshold while B1.1
    runs (eq. 9 with b2 = 0), a hysteresis."""
    spec = open_space_spec(["B1.1", charger], steps=300, charging=charging)
    threshold = 1.0 - (wander_steps - 0.5) * DRAIN
    genes = chromosome(
        spec,
        {
            ("B1.1", "1"): -0.999,
            ("B1.1", "E"): 1.0,
            ("B1.1", "x[B1.1]"): 1.0,
            ("B1.1", "b1"): 0.999 - threshold,
        },
    )
    return replay(spec, genes, generation_seed=0)


def _charging_steps(active: np.ndarray) -> tuple[int, int]:
    """First and one-past-last step of the first charging spell."""
    start = int(np.argmax(active == 1))
    end = start + int(np.argmax(active[start:] != 1))
    return start, end


def _braking_steps_from_wander(steps: int) -> int:
    """Steps until the robot, after `steps` steps at the wander speed, is at rest through a
    step (rim speeds below REST_RIM_SPEED_M_S at both ends), from the drive's own state."""
    env = KheperaVectorEnv(World.build(arena=OPEN_SPACE), 1, 1, steps + 200, 1e6)
    env.reset(0)
    for _ in range(steps):
        env.step(np.array([[0.3, 0.3]]))
    half_base = env.world.robot.wheel_base_m / 2.0
    rim = [abs(env.state[0, s.SPEED]) + abs(env.state[0, s.TURN_RATE]) * half_base]
    for k in range(1, 200):
        env.step(np.zeros((1, 2)))
        rim.append(abs(env.state[0, s.SPEED]) + abs(env.state[0, s.TURN_RATE]) * half_base)
        if rim[-1] <= REST_RIM_SPEED_M_S and rim[-2] <= REST_RIM_SPEED_M_S:
            return k - 1
    raise AssertionError("never came to rest")


def test_at_rest_a_coasting_charger_drains_until_it_stops_then_charges_exponentially():
    trace = _wander_then_charge("B3.1", "at_rest")
    active, battery = trace.active[0], trace.battery[0]
    start, end = _charging_steps(active)
    assert 145 <= start <= 155 and np.all(active[:start] == 0)
    braking = _braking_steps_from_wander(start)
    assert 5 <= braking <= 30  # the ~100 ms rise of the drive, plus its overshoot's tail
    assert end - (start + braking) >= 15
    for t in range(start, start + braking):  # coasting: eq. (7)
        assert battery[t + 1] == pytest.approx(battery[t] - DRAIN, abs=1e-15)
    for t in range(start + braking, end):  # at rest: E (1 + c_e dt)
        assert battery[t + 1] == min(1.0, battery[t] * (1.0 + C_E * DT_S))


def test_while_moving_the_first_edition_charges_from_the_first_step():
    trace = _wander_then_charge("B3.1", "while_moving")
    active, battery = trace.active[0], trace.battery[0]
    start, end = _charging_steps(active)
    for t in range(start, end):
        assert battery[t + 1] == min(1.0, battery[t] * (1.0 + C_E * DT_S))


def test_b32_delay_counts_from_the_first_at_rest_step():
    trace = _wander_then_charge("B3.2", "at_rest")
    active, battery = trace.active[0], trace.battery[0]
    start, end = _charging_steps(active)
    braking = _braking_steps_from_wander(start)
    rest = start + braking
    assert end - (rest + DELAY) >= 10
    for t in range(start, rest):
        assert battery[t + 1] == pytest.approx(battery[t] - DRAIN, abs=1e-15)
    for t in range(rest, rest + DELAY):  # standing, charger not yet on: neither drains nor gains
        assert battery[t + 1] == battery[t]
    for t in range(rest + DELAY, end):
        assert battery[t + 1] == min(1.0, battery[t] + C_D * DT_S)


@pytest.mark.parametrize("charger", ["B3.1", "B3.2"])
def test_alternating_wander_and_charging_step_by_step_buys_no_energy(charger):
    """The first edition's exploit: never at rest, so every step drains exactly as eq. (7)."""
    steps = 150
    spec = open_space_spec(["B1.1", charger], steps=steps)
    trace = replay(spec, alternating(spec, "B1.1"), generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], np.arange(steps) % 2)
    expected = 1.0 - DRAIN * np.arange(steps + 1)
    np.testing.assert_allclose(trace.battery[0], expected, atol=1e-12)

    first = open_space_spec(["B1.1", charger], steps=steps, charging="while_moving")
    old = replay(first, alternating(first, "B1.1"), generation_seed=0)
    if charger == "B3.1":  # the exploit: half the steps gain c_e E dt > the drain
        assert old.battery[0, -1] > 0.99
    else:  # B3.2's delay restarts every activation: it never charges, but never drains either
        assert old.battery[0, -1] == pytest.approx(1.0 - DRAIN * steps / 2, abs=1e-12)


def test_env_charges_at_rest_like_the_rollout():
    """KheperaVectorEnv, given the references and charging flags of a replay, reproduces its
    poses exactly and its battery to rounding (the env adds gains, the rollout multiplies)."""
    trace = _wander_then_charge("B3.1", "at_rest")
    env = KheperaVectorEnv(World.build(arena=OPEN_SPACE), 1, 1, 300, 20.0)
    obs = env.reset(0)
    battery = [obs.battery[0]]
    poses = [obs.poses[0]]
    for t in range(300):
        charging = trace.active[0, t] == 1
        refs = np.zeros((1, 2)) if charging else np.full((1, 2), 0.3)
        gain = np.array([obs.battery[0] * C_E * DT_S])
        obs = env.step(refs, charging=np.array([charging]), battery_gain=gain)
        battery.append(obs.battery[0])
        poses.append(obs.poses[0])
    np.testing.assert_array_equal(np.array(poses), trace.poses[0])
    np.testing.assert_allclose(np.array(battery), trace.battery[0], atol=1e-12)
    assert np.any(np.diff(trace.battery[0]) > 0)  # it did charge


def test_charging_and_drunkard_clock_are_validated_with_their_choices():
    with pytest.raises(ValueError, match="charging"):
        open_space_spec(["B1.1", "B3.1"], steps=10, charging="sometimes")
    with pytest.raises(ValueError, match="drunkard_clock"):
        BehaviourParams(drunkard_clock="hourly")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="charging"):
        KheperaVectorEnv(World.build(arena=OPEN_SPACE), 1, 1, 10, 1.0, charging="sometimes")  # type: ignore[arg-type]
