"""The moving obstacles' path curvature radius (docs/MODEL.md, "Third-edition model"): the
median over their moving steps of |step length| / |heading change| (a straight step counts as
an infinite radius), for B2.3's `grazing_bias_max` values, over many environment seeds of the
default arena. The paper calls B2.3's free path "slightly curved".

    PYTHONPATH=$PWD python benchmarks/obstacle_curvature.py [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from core.behaviours.params import BehaviourParams
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.world import World

STEPS = 2000  # Table I's T
SEEDS = range(40)
MOVING_STEP_M = 1e-6  # steps shorter than this (stopped against something) are left out


def step_radii(poses: np.ndarray) -> np.ndarray:
    """Curvature radius (m) of every moving step of every obstacle in a trajectory
    (steps + 1, n, 3): step length over the absolute heading change (inf when straight)."""
    length = np.hypot(*np.moveaxis(np.diff(poses[:, :, :2], axis=0), -1, 0))
    turn = np.abs((np.diff(poses[:, :, 2], axis=0) + np.pi) % (2.0 * np.pi) - np.pi)
    moving = length > MOVING_STEP_M
    with np.errstate(divide="ignore"):
        radius = np.where(turn > 0.0, length / np.where(turn > 0.0, turn, 1.0), np.inf)
    return radius[moving]


def median_radius_m(bias_max: float, seeds: range = SEEDS, steps: int = STEPS) -> float:
    """Median curvature radius of the moving obstacles' steps under this bias bound."""
    world = World.build(behaviour=BehaviourParams(grazing_bias_max=bias_max))
    n_moving = len(world.arena.moving_starts)
    radii = [step_radii(moving_obstacle_trajectory(world, s, steps, n_moving)) for s in seeds]
    return float(np.median(np.concatenate(radii)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="one JSON object")
    args = parser.parse_args()
    rows = {b: median_radius_m(b) for b in (0.05, 0.02, 0.01, 0.005, 0.004, 0.0025)}
    if args.json:
        print(json.dumps({"median_radius_m": {str(b): r for b, r in rows.items()}}))
        return
    print("grazing_bias_max  median radius (m)")
    for bias, radius in rows.items():
        print(f"{bias:16g}  {radius:8.3f}")


if __name__ == "__main__":
    main()
