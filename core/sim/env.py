"""A Gymnasium-style vector environment: B individuals x N_e copies of the Khepera.

Each individual has its own environment (its own moving obstacles, from its env seed); its
N_e copies share it but neither see nor collide with each other. Robots are rows of arrays
shaped (n_robots, ...), robot r = individual r // copies, copy r % copies.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from core.sim import state as s
from core.sim.controllers import FLEE_SPEED, THRESHOLD, TURN_SPEED, _wander_and_avoid
from core.sim.drive import at_rest_through_step, drive_step
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.sensors import HIT_MOVING_OBSTACLE, HIT_NOTHING, scratch_size, sense
from core.sim.world import World

# Termination reasons, as stored per robot.
RUNNING = 0
COLLIDED_WALL_OR_OBSTACLE = 1
COLLIDED_MOVING_OBSTACLE = 2
BATTERY_DEPLETED = 3
TERMINATION_NAMES = {
    RUNNING: "running",
    COLLIDED_WALL_OR_OBSTACLE: "collision",
    COLLIDED_MOVING_OBSTACLE: "collision_moving",
    BATTERY_DEPLETED: "battery",
}
EMPTY_BATTERY = 1e-9  # below this the battery counts as depleted (absorbs rounding)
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
    as `evaluation.charging`.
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
            self.sensors,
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
            self.sensors,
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
            self.sensors,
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


@njit(cache=True, error_model="numpy")
def _sense_only(  # type: ignore[no-untyped-def]
    state,
    t,
    copies,
    trajectories,
    env_index,
    geometry,
    sensors,
):
    near = np.empty(scratch_size(geometry, trajectories.shape[2]), dtype=np.int64)
    n_sensors = geometry[0].shape[0]
    readings = np.zeros(n_sensors)
    n_frames = trajectories.shape[0] * trajectories.shape[1]
    frames = trajectories.reshape((n_frames, trajectories.shape[2], trajectories.shape[3]))
    for i in range(state.shape[0]):
        heading = state[i, s.HEADING]
        sense(
            state[i, s.X],
            state[i, s.Y],
            math.cos(heading),
            math.sin(heading),
            n_sensors,
            geometry,
            frames,
            env_index[i // copies] * trajectories.shape[1] + t,
            frames.shape[1],
            -1,
            readings,
            near,
        )
        for j in range(n_sensors):
            sensors[i, j] = readings[j]  # no sensors[i] view: it costs two atomic NRT calls


@njit(cache=True, error_model="numpy")
def _step_all(  # type: ignore[no-untyped-def]
    state,
    refs,
    charging,
    gain,
    drain,
    charge_at_rest,
    charger_never_drains,
    t,
    copies,
    trajectories,
    env_index,
    dv,
    geometry,
    sensors,
    reason,
    termination_step,
    distance,
    at_rest,
):
    near = np.empty(scratch_size(geometry, trajectories.shape[2]), dtype=np.int64)
    n_sensors = geometry[0].shape[0]
    readings = np.zeros(n_sensors)
    n_frames = trajectories.shape[0] * trajectories.shape[1]
    frames = trajectories.reshape((n_frames, trajectories.shape[2], trajectories.shape[3]))
    for i in range(state.shape[0]):
        distance[i] = 0.0
        at_rest[i] = True  # a terminated robot stays put
        if reason[i] != RUNNING:
            continue
        speed_before = state[i, s.SPEED]
        turn_before = state[i, s.TURN_RATE]
        distance[i] = abs(drive_step(state, i, refs[i, 0], refs[i, 1], dv)) * dv[0]
        at_rest[i] = at_rest_through_step(
            speed_before, turn_before, state[i, s.SPEED], state[i, s.TURN_RATE], dv
        )
        if charging[i] and (at_rest[i] or not charge_at_rest):
            state[i, s.BATTERY] = min(1.0, max(0.0, state[i, s.BATTERY] + gain[i]))
        elif not (charging[i] and charger_never_drains):
            state[i, s.BATTERY] = max(0.0, state[i, s.BATTERY] - drain)
        heading = state[i, s.HEADING]
        hit = sense(
            state[i, s.X],
            state[i, s.Y],
            math.cos(heading),
            math.sin(heading),
            n_sensors,
            geometry,
            frames,
            env_index[i // copies] * trajectories.shape[1] + t,
            frames.shape[1],
            -1,
            readings,
            near,
        )
        for j in range(n_sensors):
            sensors[i, j] = readings[j]  # no sensors[i] view: it costs two atomic NRT calls
        if hit != HIT_NOTHING:
            reason[i] = (
                COLLIDED_MOVING_OBSTACLE
                if hit == HIT_MOVING_OBSTACLE
                else COLLIDED_WALL_OR_OBSTACLE
            )
            termination_step[i] = t
        elif state[i, s.BATTERY] <= EMPTY_BATTERY:
            reason[i] = BATTERY_DEPLETED
            termination_step[i] = t


@njit(cache=True, error_model="numpy")
def _run_wander_and_avoid(  # type: ignore[no-untyped-def]
    steps,
    t_start,
    cruise,
    refs,
    state,
    charging,
    gain,
    drain,
    charge_at_rest,
    charger_never_drains,
    copies,
    trajectories,
    env_index,
    dv,
    geometry,
    sensors,
    reason,
    termination_step,
    distance,
    at_rest,
):
    executed = 0
    for k in range(steps):
        for i in range(reason.shape[0]):
            executed += reason[i] == RUNNING
        _wander_and_avoid(sensors, cruise, refs, THRESHOLD, FLEE_SPEED, TURN_SPEED)
        _step_all(
            state,
            refs,
            charging,
            gain,
            drain,
            charge_at_rest,
            charger_never_drains,
            t_start + k + 1,
            copies,
            trajectories,
            env_index,
            dv,
            geometry,
            sensors,
            reason,
            termination_step,
            distance,
            at_rest,
        )
    return executed
