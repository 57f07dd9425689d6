"""`KheperaVectorEnv.run_wander_and_avoid`: the whole episode in one compiled call is the
Python step loop, bit for bit, on either kernel's sensing; kernel 2's environment reads
with `sense_v2`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.sim import state as s
from core.sim.controllers import wander_and_avoid
from core.sim.env import KheperaVectorEnv
from core.sim.sensors import scratch_size
from core.sim.sensors2 import N_WORK_ROWS, ray_table, sense_v2
from core.sim.world import World


@pytest.mark.parametrize("kernel", [1, 2])
def test_the_compiled_episode_equals_stepping_from_python_bit_for_bit(kernel: int) -> None:
    world = World.build()
    cruise = np.repeat(np.linspace(0.1, 0.3, 4), 3)
    stepped = KheperaVectorEnv(world, 4, 3, 700, battery_life_s=9.0, kernel=kernel)
    obs = stepped.reset([3, 4, 3, 5])
    refs = np.zeros((12, 2))
    executed = 0
    for _ in range(700):
        executed += int(12 - np.count_nonzero(obs.terminated))
        obs = stepped.step(wander_and_avoid(obs.sensors, cruise, refs))

    compiled = KheperaVectorEnv(world, 4, 3, 700, battery_life_s=9.0, kernel=kernel)
    compiled.reset([3, 4, 3, 5])
    ran = compiled.run_wander_and_avoid(cruise, np.zeros((12, 2)))
    final = compiled.observation()

    assert ran == executed
    assert 0 < executed < 12 * 700  # some robots ended, some ran: both paths exercised
    for name in ("sensors", "battery", "poses", "reason", "termination_step", "distance_m"):
        assert getattr(final, name).tobytes() == getattr(obs, name).tobytes(), name


def test_kernel_2_environment_reads_what_sense_v2_reads_at_its_poses() -> None:
    world = World.build()
    env = KheperaVectorEnv(world, 2, 3, 200, battery_life_s=9.0, kernel=2)
    obs = env.reset([1, 2])
    for _ in range(150):
        obs = env.step(wander_and_avoid(obs.sensors, np.full(6, 0.2), np.zeros((6, 2))))
    table = ray_table(world.geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    near = np.empty(scratch_size(world.geometry, env.n_moving), dtype=np.int64)
    read_any = False
    for r in range(6):
        x, y, heading = obs.poses[r]
        movers = env._trajectories[env._env_index[r // 3]]
        readings = np.zeros(world.robot.n_sensors)
        sense_v2(
            x,
            y,
            math.cos(heading),
            math.sin(heading),
            world.robot.n_sensors,
            world.geometry,
            movers,
            150,
            movers.shape[1],
            readings,
            near,
            table,
            work,
        )
        assert readings.tobytes() == obs.sensors[r].tobytes()
        read_any |= bool(readings.any())
    assert read_any  # some robot sees something: the ray loops were exercised


def test_an_unknown_environment_kernel_is_refused_naming_the_choices() -> None:
    with pytest.raises(ValueError, match="kernel=3; choose 1 or 2"):
        KheperaVectorEnv(World.build(), 1, 1, 10, battery_life_s=9.0, kernel=3)


@pytest.mark.parametrize("kernel", [1, 2])
def test_a_heading_set_from_outside_drives_with_its_own_cos_and_sin(kernel: int) -> None:
    """The step reuses the last sensing's cos and sin of a robot's heading only while the
    heading is that one: turning robots between steps gives what an environment that never
    kept them gives (a copy whose kept values are forgotten before every step)."""
    world = World.build()
    kept = KheperaVectorEnv(world, 2, 3, 60, battery_life_s=9.0, kernel=kernel)
    fresh = KheperaVectorEnv(world, 2, 3, 60, battery_life_s=9.0, kernel=kernel)
    obs = kept.reset([1, 2])
    fresh.reset([1, 2])
    refs = np.zeros((6, 2))
    for t in range(60):
        if t % 7 == 3:  # turn every robot from outside, -0.0 included
            for env in (kept, fresh):
                env.state[:, s.HEADING] = np.where(
                    np.arange(6) == 0, -0.0, env.state[:, s.HEADING] + 0.3
                )
        refs = wander_and_avoid(obs.sensors, np.full(6, 0.2), refs)
        fresh._trig[:] = np.nan
        obs = kept.step(refs)
        other = fresh.step(refs)
        for name in ("sensors", "poses", "distance_m"):
            assert getattr(obs, name).tobytes() == getattr(other, name).tobytes(), (t, name)
    assert np.isfinite(kept._trig).all()  # the kept path was taken
