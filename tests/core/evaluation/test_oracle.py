"""The oracle organiser (core.evaluation.oracle, core.study.oracle) and moving obstacles that
avoid robots (evaluation.obstacles_avoid)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from core.evaluation.evaluate import evaluate, replay, robot_keys, trajectory
from core.evaluation.oracle import oracle_evaluate
from core.evaluation.organiser import genome_layout
from core.sim.env import COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE, RUNNING
from core.spec import ExperimentSpec
from core.study.baselines import hand_coded_chromosome
from core.study.environments import validation_seeds
from core.study.oracle import oracle_episodes, oracle_validation
from core.study.plan import spec_digest
from core.um.encoding import encode_natural

QUARTET = ("B1.1", "B2.1", "B3.1", "B4.1")


def _spec(**evaluation: Any) -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": list(QUARTET)},
            "evaluation": {"copies": 3, "steps": 300, "battery_life_s": 6.0, **evaluation},
        }
    )


def _always(spec: ExperimentSpec, code: str) -> np.ndarray:
    """A chromosome whose organiser always picks `code`: constant utilities, 1 for it and
    -10 for the others (the zero-utility charger sits at 0)."""
    layout = genome_layout(spec.organiser)
    genes = np.zeros(layout.n_genes)
    for gene in layout.genes:
        if gene.kind == "coefficient" and gene.monomial == "1":
            genes[gene.index] = 1.0 if gene.behaviour == code else -10.0
    return encode_natural(layout, genes)


#: An open arena: a moving obstacle drives south straight at a robot that faces east.
HEAD_ON: dict[str, Any] = {
    "name": "head-on",
    "width_m": 1.0,
    "height_m": 1.0,
    "obstacles": [],
    "robot_starts": [(0.5, 0.25, 0.0)],
    "moving_obstacle_starts": [(0.5, 0.65, -90.0)],
}


def _head_on(**evaluation: Any) -> ExperimentSpec:
    return ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": list(QUARTET)},
            "evaluation": {"copies": 1, "steps": 400, "battery_life_s": 20.0, **evaluation},
            "behaviour": {"grazing_bias_max": 0.0},  # a straight path, onto the robot
            "arena": HEAD_ON,
        }
    )


@pytest.mark.parametrize("avoiding", ["arena", "robots"])
@pytest.mark.parametrize("code", QUARTET)
def test_the_oracle_forced_to_one_behaviour_reproduces_the_rollout_of_an_organiser_that_always_picks_it_bit_for_bit(  # noqa: E501
    code: str, avoiding: str
) -> None:
    spec = _spec(obstacles_avoid=avoiding)
    genes = _always(spec, code)
    seed = validation_seeds(1)[0]
    ordinary = evaluate(spec, genes[None], seed)
    keys = robot_keys(genes[None], seed, spec.evaluation.copies)
    index = QUARTET.index(code)
    # Decisions every 7 steps: the forced oracle steps the robot in pieces, the rollout in one.
    forced, _ = oracle_evaluate(spec, seed, every=7, force=index, keys=keys)
    assert ordinary.behaviour_share[0, index] == 1.0
    np.testing.assert_array_equal(forced.copy_fitness, ordinary.copy_fitness)
    np.testing.assert_array_equal(forced.termination, ordinary.termination)
    np.testing.assert_array_equal(forced.termination_step, ordinary.termination_step)
    np.testing.assert_array_equal(forced.behaviour_share, ordinary.behaviour_share)


def test_the_oracle_is_deterministic_and_counts_its_look_ahead() -> None:
    spec = _spec(steps=200)
    seed = validation_seeds(1)[0]
    first, cost = oracle_evaluate(spec, seed, horizon_s=0.5, every=5)
    again, cost_again = oracle_evaluate(spec, seed, horizon_s=0.5, every=5)
    np.testing.assert_array_equal(first.copy_fitness, again.copy_fitness)
    np.testing.assert_array_equal(first.termination_step, again.termination_step)
    np.testing.assert_array_equal(cost.simulated, cost_again.simulated)
    # One decision per 5 executed steps (rounded up), and each looks ahead.
    np.testing.assert_array_equal(cost.decisions, -(-cost.executed // 5))
    assert cost.steps_per_decision > 4 * 25


def test_the_oracle_stops_short_of_a_wall_that_the_task_behaviour_alone_runs_into() -> None:
    arena = {
        "name": "wall",
        "width_m": 0.5,
        "height_m": 0.5,
        "obstacles": [],
        "robot_starts": [(0.1, 0.25, 0.0)],  # facing the east wall 0.4 m away
        "moving_obstacle_starts": [],
    }
    spec = ExperimentSpec.model_validate(
        {
            "organiser": {"behaviours": ["B1.1", "B3.1"]},  # no way to turn: go or stand
            "evaluation": {"copies": 1, "steps": 250, "battery_life_s": 20.0},
            "arena": arena,
        }
    )
    seed = validation_seeds(1)[0]
    always_go, _ = oracle_evaluate(spec, seed, force=0)
    oracle, _ = oracle_evaluate(spec, seed, horizon_s=1.0, every=1)
    assert always_go.termination[0, 0] == COLLIDED_WALL_OR_OBSTACLE  # the danger is real
    assert oracle.termination[0, 0] == RUNNING
    # It went as far as it could, not nowhere: most of the 0.4 m less the body.
    assert oracle.copy_fitness[0, 0] > 0.25


def test_the_oracle_escapes_a_moving_obstacle_that_kills_a_robot_standing_still() -> None:
    spec = _head_on()
    seed = validation_seeds(1)[0]
    standing, _ = oracle_evaluate(spec, seed, force=QUARTET.index("B3.1"))
    oracle, _ = oracle_evaluate(spec, seed, horizon_s=1.0, every=1)
    assert standing.termination[0, 0] == COLLIDED_MOVING_OBSTACLE  # the danger is real
    assert oracle.termination[0, 0] == RUNNING


def test_obstacles_that_avoid_robots_turn_away_from_one_standing_in_their_path() -> None:
    charger = QUARTET.index("B3.1")
    seed = validation_seeds(1)[0]
    blind, _ = oracle_evaluate(_head_on(), seed, force=charger)
    avoiding, _ = oracle_evaluate(_head_on(obstacles_avoid="robots"), seed, force=charger)
    assert blind.termination[0, 0] == COLLIDED_MOVING_OBSTACLE
    assert avoiding.termination[0, 0] == RUNNING


def test_a_replay_with_avoiding_obstacles_records_each_copys_own_obstacles() -> None:
    spec = _spec(obstacles_avoid="robots", steps=400)
    genes = _always(spec, "B3.1")
    seed = validation_seeds(1)[0]
    trace = replay(spec, genes, seed)
    assert trace.copy_moving_obstacles is not None
    assert trace.copy_moving_obstacles.shape == (3, 401, *trajectory(spec, seed).shape[1:])
    np.testing.assert_array_equal(
        trace.result.copy_fitness, evaluate(spec, genes[None], seed).copy_fitness
    )
    # Far from every robot they move as blind ones do; somewhere a robot turned one away.
    blind = trajectory(spec, seed)
    np.testing.assert_array_equal(trace.copy_moving_obstacles[:, 0], np.stack([blind[0]] * 3))
    assert any(not np.array_equal(trace.copy_moving_obstacles[c], blind) for c in range(3))


def test_the_oracle_scores_at_least_the_hand_coded_rule_on_validation_episodes() -> None:
    spec = _spec(steps=1000)
    seeds = validation_seeds(2)
    layout = genome_layout(spec.organiser)
    from core.study.validation import validate

    hand = validate(spec, hand_coded_chromosome(layout)[None], seeds)
    episodes = oracle_episodes(spec, seeds)
    oracle = episodes.validation
    assert oracle.copy_fitness.shape == hand.copy_fitness.shape
    assert oracle.behaviours == hand.behaviours
    print(f"oracle {oracle.measure_i[0]:.2f} m, hand-coded {hand.measure_i[0]:.2f} m")
    assert oracle.measure_i[0] >= hand.measure_i[0]
    np.testing.assert_array_equal(oracle_validation(spec, seeds).copy_fitness, oracle.copy_fitness)


def test_the_oracle_refuses_kernel_1_and_settings_without_a_step() -> None:
    seed = validation_seeds(1)[0]
    with pytest.raises(ValueError, match="kernel 2"):
        oracle_evaluate(_spec(kernel=1), seed)
    with pytest.raises(ValueError, match="at least one step"):
        oracle_evaluate(_spec(), seed, horizon_s=0.001)
    with pytest.raises(ValueError, match="charge_below"):
        oracle_evaluate(_spec(), seed, charge_below=1.5)


def test_obstacles_avoid_defaults_to_the_arena_and_robots_needs_kernel_2() -> None:
    assert ExperimentSpec().evaluation.obstacles_avoid == "arena"
    with pytest.raises(ValidationError, match=r"'robots' needs evaluation\.kernel 2"):
        _spec(obstacles_avoid="robots", kernel=1)
    with pytest.raises(ValidationError, match="obstacles_avoid"):
        _spec(obstacles_avoid="sometimes")


def test_the_new_field_at_its_default_leaves_a_spec_dump_and_its_study_digest_as_they_were() -> (
    None
):
    dump = _spec().model_dump(mode="json")
    assert "obstacles_avoid" not in dump["evaluation"]
    assert spec_digest(_spec()) != spec_digest(_spec(obstacles_avoid="robots"))
    assert (
        _spec(obstacles_avoid="robots").model_dump(mode="json")["evaluation"]["obstacles_avoid"]
        == "robots"
    )


def test_the_oracle_scores_the_same_episodes_alike_whatever_the_number_of_threads() -> None:
    spec = _spec(steps=120, copies=2)
    seeds = validation_seeds(3)
    serial = oracle_episodes(spec, seeds, workers=1)
    threaded = oracle_episodes(spec, seeds, workers=3)
    np.testing.assert_array_equal(serial.validation.copy_fitness, threaded.validation.copy_fitness)
    np.testing.assert_array_equal(serial.validation.termination, threaded.validation.termination)
    assert [c.simulated.tolist() for c in serial.costs] == [
        c.simulated.tolist() for c in threaded.costs
    ]
    with pytest.raises(ValueError, match="workers"):
        oracle_episodes(spec, seeds, workers=0)
