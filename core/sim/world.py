"""Everything the kernels need to know about one simulated world, built once per run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from core.behaviours.params import BehaviourParams
from core.sim.arena import Arena, CompiledArena, compile_arena, default_arena
from core.sim.robot import KheperaParams

N_FRONT_SENSORS = 6  # moving obstacles carry only the six front sensors (paper Fig. 3)


@dataclass(frozen=True)
class World:
    """Robot model, indexed arena and packed constants for a given step length."""

    robot: KheperaParams
    arena: CompiledArena
    dt_s: float
    drive: np.ndarray
    behaviour: np.ndarray
    sensor_poses: np.ndarray  # (n_sensors, 3)
    ray_dirs: np.ndarray  # (n_sensors, rays, 2) unit vectors in the robot frame
    reach_m: float

    @classmethod
    def build(
        cls,
        arena: Arena | None = None,
        robot: KheperaParams | None = None,
        behaviour: BehaviourParams | None = None,
        dt_s: float = 0.02,
    ) -> World:
        robot = robot or KheperaParams()
        behaviour = behaviour or BehaviourParams()
        reach = robot.sensor_reach_m()
        poses = robot.sensor_array()
        angles = poses[:, 2][:, None] + robot.ray_offsets_rad()[None, :]
        ray_dirs = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        return cls(
            robot=robot,
            arena=compile_arena(arena or default_arena(), reach),
            dt_s=dt_s,
            drive=robot.drive_vector(dt_s),
            behaviour=behaviour.pack(robot.top_speed_m_s, robot.wheel_base_m),
            sensor_poses=poses,
            ray_dirs=np.ascontiguousarray(ray_dirs),
            reach_m=reach,
        )

    @property
    def geometry(self) -> tuple[Any, ...]:
        """Sensors and indexed arena in the order `core.sim.sensors.sense` unpacks them."""
        a = self.arena
        r = self.robot
        return (
            self.sensor_poses,
            self.ray_dirs,
            r.sensor_range_m,
            r.body_radius_m,
            self.reach_m,
            a.segments,
            a.circles,
            a.cell_size_m,
            a.nx,
            a.ny,
            a.seg_start,
            a.seg_items,
            a.circle_start,
            a.circle_items,
            a.segment_bounds,
        )
