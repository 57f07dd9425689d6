"""B4.1 rotational scouting and B4.2 seeking scouting."""

import math

import numpy as np
import pytest

from core.behaviours.params import BehaviourParams
from core.behaviours.scout import rotational_scout, seeking_scout
from core.sim.arena import Arena
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from tests.core.behaviours.helpers import packed


def test_rotational_scout_turns_clockwise_in_place():
    speed = BehaviourParams().scout_speed
    assert rotational_scout(packed()) == (speed, -speed)
    assert rotational_scout(packed(scout_speed=0.9)) == (0.9, -0.9)
    # Through the simulator: the heading falls (clockwise) and the centre stays put.
    arena = Arena(width_m=1.0, height_m=1.0, robot_starts=((0.5, 0.5, 0.0),))
    env = KheperaVectorEnv(World.build(arena=arena), 1, 1, 20, 1e6)
    poses = [env.reset(0).poses[0]]
    for _ in range(20):
        poses.append(env.step(np.array([rotational_scout(packed())])).poses[0])
    headings = np.unwrap(np.array(poses)[:, 2])
    assert np.all(np.diff(headings) <= 0.0) and headings[-1] < -1.0
    assert np.max(np.abs(np.array(poses)[:, :2] - 0.5)) < 1e-9


@pytest.mark.parametrize("t_s", [0.0, 0.02, 0.7, 3.3, 12.5])
@pytest.mark.parametrize(("c1", "c2"), [(2.0, 1.0), (0.5, 3.0)])
def test_seeking_scout_follows_sin_cos_pattern(t_s, c1, c2):
    left, right = seeking_scout(t_s, packed(seek_c1_rad_s=c1, seek_c2_rad_s=c2))
    assert left == pytest.approx(math.sin(c1 * t_s), abs=1e-15)
    assert right == pytest.approx(-math.cos(c2 * t_s), abs=1e-15)


def test_seeking_scout_at_start_is_a_clockwise_spin_of_one_wheel():
    assert seeking_scout(0.0, packed()) == (0.0, -1.0)
