"""A Gymnasium-style vector environment: B individuals x N_e copies of the Khepera.

Each individual has its own environment (its own moving obstacles, from its env seed); its
N_e copies share it but neither see nor collide with each other. Robots are rows of arrays
shaped (n_robots, ...), robot r = individual r // copies, copy r % copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from core.sim import state as s
from core.sim.env_steps import (
    BATTERY_DEPLETED,
    COLLIDED_MOVING_OBSTACLE,
    COLLIDED_WALL_OR_OBSTACLE,
    EMPTY_BATTERY,
    RUNNING,
    TERMINATION_NAMES,
    _run_wander_and_avoid,
    _sense_only,
    _step_all,
)
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.sensors2 import N_WORK_ROWS, ray_table
from core.sim.world import World

# The termination codes live with the compiled steps that store them; imported from here.
__all__ = [
    "BATTERY_DEPLETED",
    "COLLIDED_MOVING_OBSTACLE",
    "COLLIDED_WALL_OR_OBSTACLE",
    "EMPTY_BATTERY",
    "RUNNING",
    "TERMINATION_NAMES",
    "KheperaVectorEnv",
    "Observation",
]
_POSE = slice(s.X, s.HEADING + 1)  # x, y, heading are adjacent state columns, in this order
assert (s.X, s.Y, s.HEADING) == (0, 1, 2)


@dataclass(frozen=True)
class Observation:
    """What `reset` and `step` return, one row per robot."""

    sensors: np.ndarray  # (n_robots, n_sensors) in [0, 1]
    battery: np.ndarray  # (n_robots,) in [0, 1]
    poses: np.ndarray  # (n_robots, 3) x_m, y_m, heading_rad
    terminated: np.ndarray  # (n_robots,) bool
    reason: np.ndarray  # (n_robots,) int8 TERMINATION_* code
    termination_step: np.ndarray  # (n_robots,) int, -1 while running
    distance_m: np.ndarray  # (n_robots,) path length travelled in the last step
    at_rest: np.ndarray  # (n_robots,) bool: no wheel rim moved faster than 5 mm/s in it


class KheperaVectorEnv:
    """reset(seed) then step(wheel_references) until `steps`; terminated robots stay put.

    charging: "at_rest" (a robot marked charging gains only on steps at rest and drains
    otherwise; second edition), "at_rest_no_drain" (gains only at rest and neither drains
    nor gains otherwise; third edition) or "while_moving" (first edition: it never drains),
    as `evaluation.charging`. kernel: whose sensing the robots read with, 1
    (`core.sim.sensors.sense`, the default, which the pinned results of the bare
    environment were made with) or 2 (`core.sim.sensors2.sense_arena`, as
    `evaluation.kernel: 2`; readings may differ from kernel 1's in the last bits).
    """

    def __init__(
        self,
        world: World,
        n_individuals: int,
        copies: int,
        steps: int,
        battery_life_s: float,
        n_moving: int | None = None,
        charging: Literal["at_rest", "at_rest_no_drain", "while_moving"] = "at_rest",
        kernel: int = 1,
    ) -> None:
        starts = world.arena.robot_starts
        if copies > len(starts):
            raise ValueError(
                f"copies={copies} exceeds the arena's {len(starts)} robot start poses; "
                "lower copies or add robot_starts to the arena"
            )
        available = len(world.arena.moving_starts)
        self.n_moving = available if n_moving is None else n_moving
        if self.n_moving > available:
            raise ValueError(
                f"n_moving={self.n_moving} exceeds the arena's {available} moving obstacle starts"
            )
        if charging not in ("at_rest", "at_rest_no_drain", "while_moving"):
            raise ValueError(
                f"charging={charging!r}; choose 'at_rest', 'at_rest_no_drain' or 'while_moving'"
            )
        if kernel not in (1, 2):
            raise ValueError(f"kernel={kernel!r}; choose 1 or 2 (as evaluation.kernel)")
        self.kernel = kernel
        # kernel 2's scratch: the rays in the robot frame and in the world
        self._table = ray_table(world.geometry)
        self._work = np.zeros((N_WORK_ROWS, self._table.shape[1]))
        self.charge_at_rest = charging != "while_moving"
        self.charger_never_drains = charging == "at_rest_no_drain"
        self.world = world
        self.n_individuals = n_individuals
        self.copies = copies
        self.steps = steps
        self.drain_per_step = world.dt_s / battery_life_s
        self.n_robots = n_individuals * copies
        self._t = 0
        self._trajectories = np.zeros((1, steps + 1, 0, 3))
        self._no_charging = np.zeros(self.n_robots, dtype=np.bool_)
        self._no_gain = np.zeros(self.n_robots)
        self._env_index = np.zeros(n_individuals, dtype=np.int64)

    def reset(self, seed: int | Sequence[int]) -> Observation:
        """Start every robot at its copy's start pose with a full battery.

        seed is the environment seed of every individual, or one per individual; the
        moving-obstacle trajectory is computed once per distinct seed.
        """
        seeds = np.broadcast_to(np.asarray(seed, dtype=np.int64), (self.n_individuals,))
        unique, index = np.unique(seeds, return_inverse=True)
        self._trajectories = np.stack(
            [
                moving_obstacle_trajectory(self.world, int(u), self.steps, self.n_moving)
                for u in unique
            ]
        )
        self._env_index = index.astype(np.int64)
        self._t = 0
        starts = self.world.arena.robot_starts[: self.copies]
        self.state = np.zeros((self.n_robots, s.N_COLUMNS))
        self.state[:, [s.X, s.Y, s.HEADING]] = np.tile(starts, (self.n_individuals, 1))
        self.state[:, s.BATTERY] = 1.0
        self.sensors = np.zeros((self.n_robots, self.world.robot.n_sensors))
        self.reason = np.zeros(self.n_robots, dtype=np.int8)
        self.termination_step = np.full(self.n_robots, -1, dtype=np.int64)
        self._distance = np.zeros(self.n_robots)
        self._at_rest = np.ones(self.n_robots, dtype=np.bool_)
        # per robot (heading, cos, sin) last computed; NaN matches no heading
        self._trig = np.full((self.n_robots, 3), np.nan)
        self._sense_all()
        return self._observation()

    def moving_obstacle_poses(self, individual: int = 0, t: int | None = None) -> np.ndarray:
        """Poses (n_moving, 3) of individual's moving obstacles at step t (default: now)."""
        return self._trajectories[self._env_index[individual], self._t if t is None else t]

    def step(
        self,
        wheel_references: np.ndarray,
        charging: np.ndarray | None = None,
        battery_gain: np.ndarray | None = None,
    ) -> Observation:
        """Advance one step of dt_s with normalised (left, right) references per robot.

        Robots marked charging gain battery_gain instead of draining; with charging
        "at_rest", only on steps at rest (they drain while they still move); with
        "at_rest_no_drain", only at rest (they neither drain nor gain while they move).
        """
        if self._t >= self.steps:
            raise RuntimeError(f"the episode has ended after {self.steps} steps; call reset()")
        refs = np.ascontiguousarray(wheel_references, dtype=np.float64).reshape(self.n_robots, 2)
        if not np.isfinite(refs).all():
            raise ValueError("wheel_references must be finite")
        # The kernel only reads these: the all-false and all-zero defaults are made once.
        charge_mask = self._no_charging if charging is None else charging
        gain = self._no_gain if battery_gain is None else battery_gain
        self._t += 1
        w = self.world
        _step_all(
            self.state,
            refs,
            np.asarray(charge_mask, dtype=np.bool_),
            np.asarray(gain, dtype=np.float64),
            self.drain_per_step,
            self.charge_at_rest,
            self.charger_never_drains,
            self._t,
            self.copies,
            self._trajectories,
            self._env_index,
            w.drive,
            w.geometry,
            self.kernel,
            self._table,
            self._work,
            self.sensors,
            self._trig,
            self.reason,
            self.termination_step,
            self._distance,
            self._at_rest,
        )
        return self._observation()

    def run_wander_and_avoid(self, cruise: np.ndarray, refs: np.ndarray) -> int:
        """Drive every robot with `core.sim.controllers.wander_and_avoid` (default
        thresholds) to the end of the episode in one compiled call: what calling
        `step(wander_and_avoid(obs.sensors, cruise, refs))` until `steps` does, bit for bit,
        without Python between the steps. Returns the robot-steps executed (robots running
        before each step, summed)."""
        w = self.world
        executed = _run_wander_and_avoid(
            self.steps - self._t,
            self._t,
            np.ascontiguousarray(cruise, dtype=np.float64),
            refs,
            self.state,
            self._no_charging,
            self._no_gain,
            self.drain_per_step,
            self.charge_at_rest,
            self.charger_never_drains,
            self.copies,
            self._trajectories,
            self._env_index,
            w.drive,
            w.geometry,
            self.kernel,
            self._table,
            self._work,
            self.sensors,
            self._trig,
            self.reason,
            self.termination_step,
            self._distance,
            self._at_rest,
        )
        self._t = self.steps
        return int(executed)

    def _sense_all(self) -> None:
        w = self.world
        _sense_only(
            self.state,
            self._t,
            self.copies,
            self._trajectories,
            self._env_index,
            w.geometry,
            self.kernel,
            self._table,
            self._work,
            self.sensors,
            self._trig,
        )

    def observation(self) -> Observation:
        """What the last `reset` or `step` (or run) left, as `step` returns it."""
        return self._observation()

    def _observation(self) -> Observation:
        return Observation(
            sensors=self.sensors.copy(),
            battery=self.state[:, s.BATTERY].copy(),
            poses=self.state[:, _POSE].copy(),
            terminated=self.reason != RUNNING,
            reason=self.reason.copy(),
            termination_step=self.termination_step.copy(),
            distance_m=self._distance.copy(),
            at_rest=self._at_rest.copy(),
        )
