"""How each copy of one replayed evaluation ended, in words a newcomer reads.

A copy either survives all T steps, collides (with the arena wall, a stationary obstacle or a
moving obstacle) or runs its battery empty. `copy_outcomes` reads that from a `Trace`;
`describe` turns one into a sentence such as "collided with the arena wall at t = 5.54 s,
after 0.96 m".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from core.evaluation.evaluate import Trace
from core.sim.arena import Arena
from core.sim.env import BATTERY_DEPLETED, COLLIDED_MOVING_OBSTACLE, COLLIDED_WALL_OR_OBSTACLE
from core.sim.geometry import point_segment_distance

Ending = Literal["survived", "collided", "battery"]


@dataclass(frozen=True)
class CopyOutcome:
    """One copy: how it ended, when (s), and the metres its task behaviours travelled."""

    copy: int
    ending: Ending
    hit: str | None  # what it collided with, e.g. "the arena wall"; None unless it collided
    end_s: float  # when it ended; the evaluation's length if it survived
    steps: int  # steps it ran
    distance_m: float  # its fitness: metres travelled while a task behaviour ran

    def describe(self) -> str:
        """E.g. "survived to the end (20.0 s), 6.13 m travelled"."""
        travelled = f"{self.distance_m:.2f} m travelled"
        if self.ending == "survived":
            return f"survived to the end ({self.end_s:.1f} s), {travelled}"
        if self.ending == "collided":
            return f"collided with {self.hit} at t = {self.end_s:.2f} s, {travelled}"
        return f"battery ran empty at t = {self.end_s:.2f} s, {travelled}"


def copy_outcomes(trace: Trace, arena: Arena | None = None) -> list[CopyOutcome]:
    """Each copy's outcome in a replay of one chromosome (`core.evaluation.evaluate.replay`).

    With the arena (`spec.resolved_arena()`) a collision names the wall or a stationary
    obstacle, whichever the robot ended nearer to; without it, "a wall or an obstacle".
    """
    result = trace.result
    total = trace.active.shape[1]
    outcomes = []
    for c in range(trace.poses.shape[0]):
        reason = int(result.termination[0, c])
        step = int(result.termination_step[0, c])
        steps = total if step < 0 else step
        ending: Ending = "survived"
        hit = None
        if reason == BATTERY_DEPLETED:
            ending = "battery"
        elif reason == COLLIDED_MOVING_OBSTACLE:
            ending, hit = "collided", "a moving obstacle"
        elif reason == COLLIDED_WALL_OR_OBSTACLE:
            x, y = (float(v) for v in trace.poses[c, steps, :2])
            ending = "collided"
            hit = "a wall or an obstacle" if arena is None else nearest_fixed_thing(arena, x, y)
        outcomes.append(
            CopyOutcome(
                copy=c,
                ending=ending,
                hit=hit,
                end_s=steps * trace.dt_s,
                steps=steps,
                distance_m=float(result.copy_fitness[0, c]),
            )
        )
    return outcomes


def nearest_fixed_thing(arena: Arena, x: float, y: float) -> str:
    """ "the arena wall" or "a stationary obstacle", whichever is nearer to the point (m)."""
    wall = min(x, y, arena.width_m - x, arena.height_m - y)
    obstacle = math.inf
    for item in arena.obstacles:
        if item.circle is not None:
            cx, cy = item.circle.center
            obstacle = min(obstacle, math.hypot(x - cx, y - cy) - item.circle.radius)
        for ax, ay, bx, by in item.segments():
            obstacle = min(obstacle, point_segment_distance(x, y, ax, ay, bx, by))
    return "the arena wall" if wall <= obstacle else "a stationary obstacle"


def outcome_counts(outcomes: list[CopyOutcome]) -> str:
    """One line for all copies, e.g. "none of the 3 copies survived: 2 collided, 1 ran the
    battery empty"."""
    n = len(outcomes)
    survived = sum(o.ending == "survived" for o in outcomes)
    collided = sum(o.ending == "collided" for o in outcomes)
    emptied = sum(o.ending == "battery" for o in outcomes)
    noun = "copy" if n == 1 else "copies"
    if survived == n:
        return f"all {n} {noun} survived" if n > 1 else "the copy survived"
    head = f"none of the {n} {noun} survived" if survived == 0 else f"{survived} of {n} survived"
    rest = [f"{collided} collided"] if collided else []
    rest += [f"{emptied} ran the battery empty"] if emptied else []
    return f"{head}: {', '.join(rest)}"
