"""Floating-point operations per robot-step of `umevo bench evaluate`'s workload, counted.

`python benchmarks/op_count.py [--individuals 6] [--json]` replays individuals of the bench's
generation (kernel 1's trace), and at every executed step of every copy counts what sensing
does there: the objects the grid lists for the robot's cell (kernel 1 prefilters each, then
measures the ones that pass), the near ones, the (sensor, object) pairs tested and seen, the
ray tests; for kernel 2 the 40 rays per near object. It multiplies the counts by the
operations of each primitive (FLOPS below, a division or square root counted as one) and
adds the fixed per-step work of the polynomial (its non-zero terms, counted from the trace's
state variables), the drive and the trigonometry. The counts are exact for these
trajectories; the per-primitive costs are read off the code and are approximate.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from core.editions import merge_overrides, second_edition_overrides
from core.evaluation.evaluate import replay, trajectory, world_for
from core.evaluation.organiser import genome_layout
from core.sim.geometry import point_segment_distance
from core.spec import ExperimentSpec
from server.cli.bench import wander_avoid_chromosome

# Operations per primitive (add, mul, compare-free; div and sqrt count 1 each).
FLOPS = {
    "segment_prefilter": 6,  # bounding box and line distance (kernel 1)
    "point_segment": 17,  # point_segment_distance
    "circle_distance": 6,
    "ray_dir": 6,  # a ray's direction rotated by the heading
    "sensor_pos": 8,
    "ray_segment": 15,  # ray_segment (two divisions)
    "ray_circle": 13,
    "fall_off": 4,
    "drive": 60,  # advance_speeds + pose
    "shadow": 30,  # the own-motion credit's second advance_speeds
    "trig": 20,  # one sin or cos, as libm's polynomial
}


def count(individuals: int = 6) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(
        merge_overrides(
            second_edition_overrides(),
            {"evaluation": {"copies": 5, "steps": 2000, "battery_life_s": 1e6, "kernel": 1}},
        )
    )
    world = world_for(spec)
    arena = world.arena
    movers = trajectory(spec, 1000)
    reach = world.reach_m
    sensor_range = world.robot.sensor_range_m
    body = world.robot.body_radius_m
    poses = world.sensor_poses
    n_rays = world.ray_dirs.shape[1]
    layout = genome_layout(spec.organiser)
    rng = np.random.default_rng(0)
    base = wander_avoid_chromosome(spec)
    totals = {
        "steps": 0,
        "listed": 0,
        "near": 0,
        "pairs_tested": 0,
        "pairs_seen": 0,
        "steps_with_near": 0,
        "poly_terms": 0,
    }
    for _ in range(individuals):
        genes = base + rng.normal(0.0, 0.01, size=layout.n_genes)
        trace = replay(spec, genes, 1000)
        for c in range(trace.poses.shape[0]):
            executed = int((trace.active[c] >= 0).sum())
            for t in range(executed):
                x, y, heading = trace.poses[c, t + 1]
                totals["steps"] += 1
                cos_h, sin_h = math.cos(heading), math.sin(heading)
                ix = min(arena.nx - 1, max(0, int(x / arena.cell_size_m)))
                iy = min(arena.ny - 1, max(0, int(y / arena.cell_size_m)))
                cell = iy * arena.nx + ix
                segs = arena.seg_items[arena.seg_start[cell] : arena.seg_start[cell + 1]]
                circles = arena.circle_items[
                    arena.circle_start[cell] : arena.circle_start[cell + 1]
                ]
                totals["listed"] += len(segs) + len(circles) + movers.shape[1]
                near: list[tuple[str, tuple[float, ...]]] = []
                for k in segs:
                    seg = tuple(arena.segments[k])
                    if point_segment_distance(x, y, *seg) < reach:
                        near.append(("s", seg))
                for k in circles:
                    cx, cy, r = arena.circles[k]
                    if math.hypot(x - cx, y - cy) - r < reach:
                        near.append(("c", (cx, cy, r)))
                for q in range(movers.shape[1]):
                    cx, cy = movers[t + 1, q, :2]
                    if math.hypot(x - cx, y - cy) - body < reach:
                        near.append(("c", (cx, cy, body)))
                totals["near"] += len(near)
                totals["steps_with_near"] += bool(near)
                for j in range(poses.shape[0]):
                    sx = x + cos_h * poses[j, 0] - sin_h * poses[j, 1]
                    sy = y + sin_h * poses[j, 0] + cos_h * poses[j, 1]
                    for kind, shape in near:
                        totals["pairs_tested"] += 1
                        if kind == "s":
                            d = point_segment_distance(sx, sy, *shape)
                        else:
                            d = math.hypot(sx - shape[0], sy - shape[1]) - shape[2]
                        totals["pairs_seen"] += d < sensor_range
                if t + 1 < executed:
                    z = np.concatenate(
                        [
                            trace.sensors[c, t + 1],
                            [trace.battery[c, t + 1]],
                            trace.abstract[c, t + 1],
                        ]
                    )
                    nonzero = int(np.count_nonzero(z))
                    # constant + linear + pairs, each term a multiply and an add per utility
                    terms = 1 + nonzero + nonzero * (nonzero + 1) // 2
                    totals["poly_terms"] += terms * layout.n_utilities
    steps = totals["steps"]
    per = {key: value / steps for key, value in totals.items() if key != "steps"}
    f = FLOPS
    n_rays_all = poses.shape[0] * n_rays
    common = per["poly_terms"] * 2 + f["drive"] + f["shadow"]
    sensing_1 = (
        per["listed"] * f["segment_prefilter"]
        + per["near"] * f["point_segment"]
        + per["pairs_tested"] * (f["segment_prefilter"] + f["point_segment"])
        + per["pairs_seen"] * n_rays * (f["ray_dir"] + f["ray_segment"] + f["fall_off"])
        + per["steps_with_near"] * poses.shape[0] * f["sensor_pos"]
    )
    sensing_2 = (
        per["listed"] * f["segment_prefilter"]
        + per["near"] * f["point_segment"]
        + per["steps_with_near"] * n_rays_all * (f["sensor_pos"] + f["ray_dir"] + f["fall_off"])
        + per["near"] * n_rays_all * (f["point_segment"] + f["ray_segment"])
    )
    return {
        "benchmark": "op_count",
        "robot_steps_counted": steps,
        "per_robot_step": per,
        "flops_per_robot_step": {
            "kernel_1": {
                "sensing": sensing_1,
                "polynomial": per["poly_terms"] * 2,
                "drive_and_credit": f["drive"] + f["shadow"],
                "trig": 4 * f["trig"],
                "total": sensing_1 + common + 4 * f["trig"],
            },
            "kernel_2": {
                "sensing": sensing_2,
                "polynomial": per["poly_terms"] * 2,
                "drive_and_credit": f["drive"] + f["shadow"],
                "trig": 2 * f["trig"],
                "total": sensing_2 + common + 2 * f["trig"],
            },
        },
        "flops_per_primitive": FLOPS,
    }


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--individuals", type=int, default=6)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = count(args.individuals)
    print(json.dumps(figures, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
