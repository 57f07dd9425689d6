"""evaluation.charging: a charging behaviour gains energy only on steps the robot is at rest;
before that a robot still coasting neither drains nor gains (third edition, `at_rest_no_drain`:
Sect. V-B, robots consume energy "in all but the battery charging behaviors (B3.x)") or
drains as eq. (7) says (second edition, `at_rest`)."""

from __future__ import annotations

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.sim import state as s
from core.sim.drive import REST_RIM_SPEED_M_S
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from tests.core.evaluation.organisers import OPEN_SPACE, alternating, chromosome, open_space_spec

DT_S = 0.02
DRAIN = DT_S / 20.0  # per step: eq. (7) with T_B = 20 s
C_E = BehaviourParams().charge_exponential_rate_per_s
C_D = BehaviourParams().charge_linear_rate_per_s
DELAY = BehaviourParams().charge_delay_steps
EIGHT_CHARGERS = ["B1.1", "B1.2", "B2.1", "B2.2", "B3.1", "B3.2", "B4.1", "B4.2"]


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
    spec = open_space_spec(["B1.1", charger], steps=steps, charging="at_rest")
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


@pytest.mark.parametrize("charging", ["at_rest", "at_rest_no_drain"])
def test_env_charges_at_rest_like_the_rollout(charging):
    """KheperaVectorEnv, given the references and charging flags of a replay, reproduces its
    poses exactly and its battery to rounding (the env adds gains, the rollout multiplies)."""
    trace = _wander_then_charge("B3.1", charging)
    env = KheperaVectorEnv(World.build(arena=OPEN_SPACE), 1, 1, 300, 20.0, charging=charging)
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


@pytest.mark.parametrize("charger", ["B3.1", "B3.2"])
def test_no_drain_a_coasting_charger_neither_drains_nor_gains_until_it_stops(charger):
    trace = _wander_then_charge(charger, "at_rest_no_drain")
    active, battery = trace.active[0], trace.battery[0]
    start, end = _charging_steps(active)
    rest = start + _braking_steps_from_wander(start)
    delay = DELAY if charger == "B3.2" else 0
    assert end - (rest + delay) >= 10
    for t in range(start):  # wandering: eq. (7)
        assert battery[t + 1] == pytest.approx(battery[t] - DRAIN, abs=1e-15)
    for t in range(start, rest + delay):  # stopping (and B3.2's delay): neither
        assert battery[t + 1] == battery[t]
    for t in range(rest + delay, end):  # at rest: the charging law
        gained = battery[t] * (1.0 + C_E * DT_S) if charger == "B3.1" else battery[t] + C_D * DT_S
        assert battery[t + 1] == min(1.0, gained)
    # The second edition's robot drained through the same stop: it ends below.
    drained = _wander_then_charge(charger, "at_rest").battery[0]
    assert drained[rest] == pytest.approx(battery[rest] - (rest - start) * DRAIN, abs=1e-12)


@pytest.mark.parametrize("charger", ["B3.1", "B3.2"])
def test_no_drain_alternating_wander_and_charging_drains_only_in_the_wander_steps(charger):
    """Never at rest, so no charging step gains; and none drains (Sect. V-B): the battery
    falls by eq. (7) in the B1.1 steps alone, not enough to make flickering pay."""
    steps = 150
    spec = open_space_spec(["B1.1", charger], steps=steps, charging="at_rest_no_drain")
    trace = replay(spec, alternating(spec, "B1.1"), generation_seed=0)
    np.testing.assert_array_equal(trace.active[0], np.arange(steps) % 2)
    wandered = np.concatenate([[0], np.cumsum(trace.active[0] == 0)])
    np.testing.assert_allclose(trace.battery[0], 1.0 - DRAIN * wandered, atol=1e-12)


@pytest.mark.parametrize("behaviours", [EIGHT_CHARGERS, ["B1.2", "B2.2", "B3.2", "B4.1"]])
def test_no_drain_a_robot_in_a_charging_behaviour_never_loses_energy(behaviours):
    """Paper Sect. V-B: "Robots consume energy according to Eq. 7 in all but the battery
    charging behaviors (B3.x)": on no step a charging behaviour runs does the battery fall;
    on every other step it falls by eq. (7) exactly (to rounding of the repeated drain).
    Random organisers and
    perturbed hand-coded ones, in the default arena under the default model."""
    spec = ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": behaviours, "degree": 1},
            "evaluation": {"copies": 3, "steps": 600, "battery_life_s": 4.0},
        }
    )
    assert spec.evaluation.charging == "at_rest_no_drain"  # the third edition's default
    layout = genome_layout(spec.organiser)
    chargers = [i for i, code in enumerate(layout.behaviours) if code.startswith("B3")]
    drain = spec.evaluation.dt_s / spec.evaluation.battery_life_s
    rng = np.random.default_rng(4)
    designer = hand_coded_chromosome(layout)  # charges below E = 0.25
    population = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, size=(6, layout.n_genes)),
            designer + rng.normal(0.0, 0.02, size=(6, layout.n_genes)),
        ]
    )
    charging_steps = 0
    for genes in population:
        trace = replay(spec, genes, generation_seed=5)
        for copy in range(spec.evaluation.copies):
            active = trace.active[copy]
            ran = active >= 0
            change = np.diff(trace.battery[copy])[ran]
            charging = np.isin(active[ran], chargers)
            charging_steps += int(charging.sum())
            assert np.all(change[charging] >= 0.0)
            alive = trace.battery[copy][:-1][ran][~charging] > drain
            np.testing.assert_allclose(change[~charging][alive], -drain, atol=1e-12)
    assert charging_steps > 100  # the organisers did charge, or try to


def test_charging_and_drunkard_clock_are_validated_with_their_choices():
    with pytest.raises(ValueError, match="charging"):
        open_space_spec(["B1.1", "B3.1"], steps=10, charging="sometimes")
    with pytest.raises(ValueError, match="drunkard_clock"):
        BehaviourParams(drunkard_clock="hourly")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="charging"):
        KheperaVectorEnv(World.build(arena=OPEN_SPACE), 1, 1, 10, 1.0, charging="sometimes")  # type: ignore[arg-type]
