"""Reproducibility: a rollout is a pure function of its seeds and its own inputs."""

import subprocess
import sys
from pathlib import Path

import numpy as np

from core.sim.env import KheperaVectorEnv
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.world import World
from tests.core.sim.helpers import reactive_policy, rollout, rollout_digest

REPO_ROOT = Path(__file__).resolve().parents[3]


def test_same_seed_bit_identical_rollout():
    poses_a, sensors_a, reason_a = rollout(3, 11, steps=400, copies=4)
    poses_b, sensors_b, reason_b = rollout(3, 11, steps=400, copies=4)
    np.testing.assert_array_equal(poses_a, poses_b)
    np.testing.assert_array_equal(sensors_a, sensors_b)
    np.testing.assert_array_equal(reason_a, reason_b)
    # Resetting the same env replays it too.
    env = KheperaVectorEnv(World.build(), 1, 2, 100, 30.0)
    runs = []
    for _ in range(2):
        obs = env.reset(4)
        trace = [obs.poses]
        for _ in range(100):
            obs = env.step(reactive_policy(obs))
            trace.append(obs.poses)
        runs.append(np.array(trace))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_different_seeds_differ():
    steps = 1500
    world = World.build()
    a = moving_obstacle_trajectory(world, 1, steps, 4)
    b = moving_obstacle_trajectory(world, 2, steps, 4)
    assert not np.array_equal(a[1:], b[1:])
    # The robots see different moving obstacles, so their readings (and so paths) differ.
    poses_a, sensors_a, _ = rollout(1, 1, steps=steps, copies=8, world=world)
    poses_b, sensors_b, _ = rollout(1, 2, steps=steps, copies=8, world=world)
    assert not np.array_equal(sensors_a, sensors_b)
    assert not np.array_equal(poses_a, poses_b)


def test_rollout_independent_of_batch_size():
    seeds = [1000 + 7 * k for k in range(100)]
    # In the big batch each seed sits at a scrambled position.
    order = np.random.default_rng(0).permutation(100)
    big_seeds = [seeds[k] for k in order]
    where = {int(k): pos for pos, k in enumerate(order)}
    copies, steps = 3, 300
    solo, _, _ = rollout(1, [seeds[0]], steps=steps, copies=copies)
    seven, _, _ = rollout(7, seeds[:7], steps=steps, copies=copies)
    hundred, _, _ = rollout(100, big_seeds, steps=steps, copies=copies)

    def robots(poses: np.ndarray, individual: int) -> np.ndarray:
        return poses[:, individual * copies : (individual + 1) * copies]

    np.testing.assert_array_equal(robots(solo, 0), robots(seven, 0))
    for k in range(7):
        np.testing.assert_array_equal(robots(seven, k), robots(hundred, where[k]))
    # Not vacuous: the robots move, and each individual's path depends on its seed.
    assert np.abs(solo[-1] - solo[0]).max() > 0.1
    for k in range(1, 7):
        assert not np.array_equal(robots(seven, 0), robots(seven, k))


def test_moving_obstacle_poses_follow_the_individuals_seed():
    world = World.build()
    env = KheperaVectorEnv(world, 3, 1, 50, 30.0)
    env.reset([7, 8, 7])
    want_7 = moving_obstacle_trajectory(world, 7, 50, 4)
    want_8 = moving_obstacle_trajectory(world, 8, 50, 4)
    for t in (0, 1, 25, 50):
        np.testing.assert_array_equal(env.moving_obstacle_poses(0, t), want_7[t])
        np.testing.assert_array_equal(env.moving_obstacle_poses(1, t), want_8[t])
        np.testing.assert_array_equal(env.moving_obstacle_poses(2, t), want_7[t])


def test_determinism_across_processes():
    code = "from tests.core.sim.helpers import rollout_digest; print(rollout_digest(21))"
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert result.stdout.strip() == rollout_digest(21)
