"""`KheperaVectorEnv.run_wander_and_avoid`: the whole episode in one compiled call is the
Python step loop, bit for bit."""

from __future__ import annotations

import numpy as np

from core.sim.controllers import wander_and_avoid
from core.sim.env import KheperaVectorEnv
from core.sim.world import World


def test_the_compiled_episode_equals_stepping_from_python_bit_for_bit() -> None:
    world = World.build()
    cruise = np.repeat(np.linspace(0.1, 0.3, 4), 3)
    stepped = KheperaVectorEnv(world, 4, 3, 700, battery_life_s=9.0)
    obs = stepped.reset([3, 4, 3, 5])
    refs = np.zeros((12, 2))
    executed = 0
    for _ in range(700):
        executed += int(12 - np.count_nonzero(obs.terminated))
        obs = stepped.step(wander_and_avoid(obs.sensors, cruise, refs))

    compiled = KheperaVectorEnv(world, 4, 3, 700, battery_life_s=9.0)
    compiled.reset([3, 4, 3, 5])
    ran = compiled.run_wander_and_avoid(cruise, np.zeros((12, 2)))
    final = compiled.observation()

    assert ran == executed
    assert 0 < executed < 12 * 700  # some robots ended, some ran: both paths exercised
    for name in ("sensors", "battery", "poses", "reason", "termination_step", "distance_m"):
        assert getattr(final, name).tobytes() == getattr(obs, name).tobytes(), name
