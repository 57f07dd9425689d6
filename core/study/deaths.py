"""How robots die: for every copy of every validation episode that ends early, what the robot
was doing, what killed it, from which side, and how long its sensors had warned it.

The records come from `core.evaluation.evaluate.replay`, the validation episode re-run with
its per-step trace by the very kernel that evaluates (no second copy of the physics): its
copies' fitness and endings equal `evaluate`'s bit for bit, which `trace_lives` checks. The
geometric readings of a trace (`bearing_deg`, `sector`, `warning`, `motion`) are pure
functions of arrays, so they are tested on constructed cases.

Conventions (docs/MODEL.md sect. 12.3):

- *bearing*: the direction of the killer from the robot's centre, relative to its heading at
  the kill, in degrees in (-180, 180], positive to the robot's left; the killer's point is the
  moving obstacle's centre, or the nearest point of the wall or stationary obstacle;
- *sector*: front |bearing| <= 45, left 45 < bearing <= 135, right -135 <= bearing < -45,
  rear otherwise (the Khepera's six front sensors look into front, left and right; its two
  rear sensors into rear);
- *warning*: a sensor reading is what the robot read at the start of a step; the warning
  time is the time from the first reading of the unbroken run of steps with some reading
  above 0 that ends at the kill, to the kill (0 when the last reading before it was all 0);
  *warned* says whether any reading was above 0 in the `WARNING_WINDOW_S` before the kill;
- *motion* over the last step: `stopped` (no wheel rim faster than 5 mm/s, the charging
  model's rest), `turning` (the wheels turn in opposite directions: |v| < |omega| L / 2),
  else `forward` or `backward` by the sign of the forward speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.evaluation.evaluate import Trace, evaluate, replay, world_for
from core.sim.arena import Arena, arena_segments_and_circles
from core.sim.drive import REST_RIM_SPEED_M_S
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, RUNNING
from core.spec import ExperimentSpec

WARNING_WINDOW_S = 0.2
SECTORS = ("front", "left", "rear", "right")
CAUSES = ("wall", "stationary", "moving", "battery")
MOTIONS = ("stopped", "turning", "forward", "backward")
_WALLS = 4  # the first four segments of an arena are its walls


@dataclass(frozen=True)
class Death:
    """One copy that ended before the episode's end."""

    episode: int
    copy: int
    step: int  # the step that ended it (its termination step)
    time_s: float
    cause: str  # one of CAUSES
    behaviour: str  # the behaviour active in the last step
    motion: str  # one of MOTIONS, over the last step
    bearing_deg: float | None  # collisions only
    sector: str | None  # collisions only
    warning_s: float | None  # collisions only
    warned: bool | None  # collisions only: a reading above 0 within WARNING_WINDOW_S


@dataclass(frozen=True)
class Lives:
    """Every copy of every episode of one organiser: when it ended, and how."""

    time_s: np.ndarray  # (K * N_e,) time of death, or the episode's length if it survived
    died: np.ndarray  # (K * N_e,) bool
    cause: tuple[str, ...]  # (K * N_e,) one of CAUSES, or "survived"
    copy_fitness: np.ndarray  # (K, N_e) as the traced episodes credited it
    termination: np.ndarray  # (K, N_e) int8 codes, as the traced episodes ended
    deaths: tuple[Death, ...]
    horizon_s: float  # the episode's length


def wrap_deg(angle: float) -> float:
    """An angle in degrees folded into (-180, 180]."""
    folded = math.fmod(angle, 360.0)
    if folded > 180.0:
        folded -= 360.0
    elif folded <= -180.0:
        folded += 360.0
    return folded


def bearing_deg(x: float, y: float, heading_rad: float, px: float, py: float) -> float:
    """Direction of the point (px, py) seen from a robot at (x, y) facing heading_rad, in
    degrees relative to its heading, positive to its left, in (-180, 180]."""
    return wrap_deg(math.degrees(math.atan2(py - y, px - x) - heading_rad))


def sector(bearing: float) -> str:
    """front, left, rear or right (see the module's conventions)."""
    if abs(bearing) <= 45.0:
        return "front"
    if 45.0 < bearing <= 135.0:
        return "left"
    if -135.0 <= bearing < -45.0:
        return "right"
    return "rear"


def warning(
    readings: np.ndarray, dt_s: float, window_s: float = WARNING_WINDOW_S
) -> tuple[float, bool]:
    """(warning time in s, warned) from the readings (n, n_sensors) of the n steps before a
    kill, the last row the reading at the start of the kill's step."""
    seen = (
        np.asarray(readings).max(axis=1, initial=0.0) > 0.0 if len(readings) else np.zeros(0, bool)
    )
    window = max(1, round(window_s / dt_s))
    warned = bool(seen[-window:].any())
    if not seen.size or not seen[-1]:
        return 0.0, warned
    quiet = np.flatnonzero(~seen)
    first = int(quiet[-1]) + 1 if quiet.size else 0
    return (seen.size - first) * dt_s, warned


def motion(before: np.ndarray, after: np.ndarray, dt_s: float, half_wheel_base_m: float) -> str:
    """How the robot moved from pose `before` to `after` (x, y, heading_rad) in one step."""
    dx, dy = float(after[0] - before[0]), float(after[1] - before[1])
    dtheta = math.radians(wrap_deg(math.degrees(float(after[2] - before[2]))))
    mid = float(before[2]) + dtheta / 2.0  # the chord of an arc points along its mid heading
    speed = (dx * math.cos(mid) + dy * math.sin(mid)) / dt_s
    rim = abs(dtheta / dt_s) * half_wheel_base_m
    if abs(speed) + rim <= REST_RIM_SPEED_M_S:
        return "stopped"
    if abs(speed) < rim:
        return "turning"
    return "forward" if speed > 0.0 else "backward"


def nearest_fixed_point(arena: Arena, x: float, y: float) -> tuple[str, float, float]:
    """("wall" or "stationary", px, py): the nearest point of the arena's walls and
    stationary obstacles to (x, y), and what it belongs to."""
    segments, circles = arena_segments_and_circles(arena)
    a, edge = segments[:, :2], segments[:, 2:] - segments[:, :2]
    length2 = np.einsum("ij,ij->i", edge, edge)
    t = np.clip(
        ((np.array([x, y]) - a) * edge).sum(axis=1) / np.where(length2 > 0, length2, 1), 0, 1
    )
    points = a + t[:, None] * edge
    distance = np.hypot(points[:, 0] - x, points[:, 1] - y)
    k = int(np.argmin(distance))
    best = ("wall" if k < _WALLS else "stationary", float(points[k, 0]), float(points[k, 1]))
    nearest = float(distance[k])
    for cx, cy, radius in circles:
        gap = math.hypot(x - cx, y - cy)
        if gap - radius < nearest:
            nearest = gap - radius
            scale = radius / gap if gap > 0 else 0.0
            best = ("stationary", cx + (x - cx) * scale, cy + (y - cy) * scale)
    return best


def death_of(spec: ExperimentSpec, trace: Trace, episode: int, copy: int) -> Death | None:
    """The death of one copy of a traced episode, or None if it survived."""
    code = int(trace.result.termination[0, copy])
    if code == RUNNING:
        return None
    step = int(trace.result.termination_step[0, copy])
    x, y, heading = (float(v) for v in trace.poses[copy, step])
    behaviours = trace.result.behaviours
    how = motion(
        trace.poses[copy, step - 1],
        trace.poses[copy, step],
        trace.dt_s,
        world_for(spec).robot.wheel_base_m / 2.0,
    )
    behaviour = behaviours[int(trace.active[copy, step - 1])]
    if code == BATTERY_DEPLETED:
        return Death(episode, copy, step, step * trace.dt_s, "battery", behaviour, how,
                     None, None, None, None)  # fmt: skip
    if code == COLLIDED_MOVING_OBSTACLE:
        movers = trace.moving_obstacles[step, :, :2]
        k = int(np.argmin(np.hypot(movers[:, 0] - x, movers[:, 1] - y)))
        cause, px, py = "moving", float(movers[k, 0]), float(movers[k, 1])
    else:
        cause, px, py = nearest_fixed_point(spec.resolved_arena(), x, y)
    bearing = bearing_deg(x, y, heading, px, py)
    warned_s, warned = warning(trace.sensors[copy, :step], trace.dt_s)
    return Death(
        episode=episode,
        copy=copy,
        step=step,
        time_s=step * trace.dt_s,
        cause=cause,
        behaviour=behaviour,
        motion=how,
        bearing_deg=bearing,
        sector=sector(bearing),
        warning_s=warned_s,
        warned=warned,
    )


def trace_lives(spec: ExperimentSpec, chromosome: np.ndarray, seeds: Sequence[int]) -> Lives:
    """Every copy of every episode of `seeds` for one organiser, from traced replays; each
    traced episode is checked against the untraced evaluation, bit for bit."""
    horizon = spec.evaluation.steps * spec.evaluation.dt_s
    times, died, causes, fitness, endings, deaths = [], [], [], [], [], []
    genes = np.asarray(chromosome, dtype=np.float64)
    for k, seed in enumerate(seeds):
        trace = replay(spec, genes, seed)
        untraced = evaluate(spec, genes[None], seed)
        if not (
            np.array_equal(trace.result.copy_fitness, untraced.copy_fitness)
            and np.array_equal(trace.result.termination_step, untraced.termination_step)
        ):
            raise RuntimeError(f"the traced replay of episode {k} differs from its evaluation")
        fitness.append(trace.result.copy_fitness[0])
        endings.append(trace.result.termination[0])
        for c in range(spec.evaluation.copies):
            death = death_of(spec, trace, k, c)
            times.append(horizon if death is None else death.time_s)
            died.append(death is not None)
            causes.append("survived" if death is None else death.cause)
            if death is not None:
                deaths.append(death)
    return Lives(
        time_s=np.array(times, dtype=np.float64),
        died=np.array(died, dtype=bool),
        cause=tuple(causes),
        copy_fitness=np.stack(fitness),
        termination=np.stack(endings),
        deaths=tuple(deaths),
        horizon_s=horizon,
    )
