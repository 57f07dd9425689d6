"""Shared set-ups for the simulator tests: hand-made arenas, a reactive policy, rollouts."""

from __future__ import annotations

import hashlib
import math

import numpy as np

from core.sim.arena import Arena
from core.sim.env import KheperaVectorEnv, Observation
from core.sim.world import World

DT_S = 0.02
LONG_BATTERY_S = 1.0e6  # never runs out within a test


def empty_arena(
    x: float = 0.5, y: float = 0.5, heading_deg: float = 0.0, side_m: float = 1.0, **kwargs
) -> Arena:
    """A walled square with no obstacles and a single robot start."""
    return Arena(width_m=side_m, height_m=side_m, robot_starts=((x, y, heading_deg),), **kwargs)


def single_robot_env(
    arena: Arena, steps: int = 100, battery_life_s: float = LONG_BATTERY_S, dt_s: float = DT_S
) -> KheperaVectorEnv:
    return KheperaVectorEnv(World.build(arena=arena, dt_s=dt_s), 1, 1, steps, battery_life_s)


def drive_constant(
    env: KheperaVectorEnv, left: float, right: float, steps: int, seed: int = 0
) -> np.ndarray:
    """Poses (steps + 1, 3) of robot 0 under constant references, starting at reset."""
    poses = [env.reset(seed).poses[0]]
    refs = np.array([[left, right]] * env.n_robots)
    for _ in range(steps):
        poses.append(env.step(refs).poses[0])
    return np.array(poses)


def reactive_policy(obs: Observation) -> np.ndarray:
    """Slow down near anything and turn in place away from it; push on from behind.

    Each robot's references depend only on its own readings and battery.
    """
    s = obs.sensors
    left_side = s[:, :3].max(axis=1)
    right_side = s[:, 3:6].max(axis=1)
    near = np.maximum(left_side, right_side)
    forward = 0.12 * (1.0 - np.minimum(1.0, 4.0 * near)) + 0.1 * s[:, 6:].max(axis=1)
    forward += 0.02 * obs.battery
    turn = 0.6 * np.sign(left_side - right_side + 1e-12) * (near > 0.0)
    return np.column_stack([forward + turn, forward - turn])


def rollout(
    n_individuals: int,
    seeds: int | list[int],
    steps: int = 300,
    copies: int = 3,
    world: World | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses (steps + 1, n_robots, 3), sensors (steps + 1, n_robots, 8) and final reasons."""
    env = KheperaVectorEnv(world or World.build(), n_individuals, copies, steps, 30.0)
    obs = env.reset(seeds)
    poses = [obs.poses]
    sensors = [obs.sensors]
    for _ in range(steps):
        obs = env.step(reactive_policy(obs))
        poses.append(obs.poses)
        sensors.append(obs.sensors)
    return np.array(poses), np.array(sensors), obs.reason


def rollout_digest(seed: int, steps: int = 300) -> str:
    """SHA-256 of the poses and readings of a small default-arena rollout."""
    poses, sensors, _ = rollout(2, [seed, seed + 1], steps=steps)
    digest = hashlib.sha256(np.ascontiguousarray(poses).tobytes())
    digest.update(np.ascontiguousarray(sensors).tobytes())
    return digest.hexdigest()


def flat_wall_reading(
    wall_distance_m: float,
    sensor_pose_mm_deg: tuple[float, float, float],
    aperture_rad: float,
    rays: int,
    range_m: float,
) -> float:
    """Eq. (6) by hand for an infinite wall perpendicular to the robot's x axis, ahead of it.

    wall_distance_m is measured from the body centre along the heading. Part k of the aperture
    looks along phi_k; its centre ray meets the wall at (distance from the sensor to the wall)
    / cos(sensor heading + phi_k), and adds (1/rays) max(0, 1 - d/D)^2.
    """
    x_mm, _, heading_deg = sensor_pose_mm_deg
    to_wall = wall_distance_m - x_mm / 1000.0
    total = 0.0
    for k in range(rays):
        phi = -aperture_rad / 2.0 + (k + 0.5) * aperture_rad / rays
        cos_angle = math.cos(math.radians(heading_deg) + phi)
        if cos_angle <= 1e-12:
            continue  # looks parallel to or away from the wall
        d = to_wall / cos_angle
        total += max(0.0, 1.0 - d / range_m) ** 2 / rays
    return min(1.0, total)
