"""What one sensing call costs on each kernel: `python benchmarks/sense_cost.py [--json]`.

Replays individuals of `umevo bench evaluate`'s generation (kernel 1) and calls, at every pose
their robots took, kernel 1's `sense`, kernel 2's `sense_v2` (the arena as a tuple), kernel 2's
`sense_arena` (the arena unpacked once, as the step loops call it) and `sense` with no sensor
(the grid scan and contact test alone), each over all poses in one compiled loop; reports the best
of --repeats by process CPU time, in ns per call, and the share of poses at which some
sensor reads something. The readings' sums are printed too: they agree to rounding.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np
from numba import njit

from core.editions import merge_overrides, second_edition_overrides
from core.evaluation.evaluate import replay, trajectory, world_for
from core.sim.sensors import scratch_size, sense
from core.sim.sensors2 import N_WORK_ROWS, arena, ray_table, sense_arena, sense_v2
from core.spec import ExperimentSpec
from server.cli.bench import wander_avoid_chromosome


@njit(cache=True, error_model="numpy")
def _calls(poses, frames, geometry, movers, mode):  # type: ignore[no-untyped-def]
    near = np.empty(scratch_size(geometry, movers.shape[1]), dtype=np.int64)
    table = ray_table(geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    out = np.zeros(8)
    (
        n_rays,
        sensor_range,
        body_radius,
        reach,
        segments,
        circles,
        cell_size,
        nx,
        ny,
        seg_start,
        seg_items,
        circle_start,
        circle_items,
        bounds,
    ) = arena(geometry)
    total = 0.0
    reading = 0
    for i in range(poses.shape[0]):
        c = math.cos(poses[i, 2])
        s = math.sin(poses[i, 2])
        x = poses[i, 0]
        y = poses[i, 1]
        if mode == 0:
            sense(x, y, c, s, 8, geometry, movers, frames[i], movers.shape[1], -1, out, near)
        elif mode == 1:
            sense_v2(
                x, y, c, s, 8, geometry, movers, frames[i], movers.shape[1], out, near, table, work
            )
        elif mode == 3:
            sense_arena(
                x,
                y,
                c,
                s,
                8,
                n_rays,
                sensor_range,
                body_radius,
                reach,
                segments,
                circles,
                cell_size,
                nx,
                ny,
                seg_start,
                seg_items,
                circle_start,
                circle_items,
                bounds,
                movers,
                frames[i],
                movers.shape[1],
                out,
                near,
                table,
                work,
            )
        else:
            sense(x, y, c, s, 0, geometry, movers, frames[i], movers.shape[1], -1, out, near)
        total += out.sum()
        reading += out.sum() > 0.0
    return total, reading


def measure(individuals: int = 6, repeats: int = 3) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(
        merge_overrides(
            second_edition_overrides(),
            {"evaluation": {"copies": 5, "steps": 2000, "battery_life_s": 1e6, "kernel": 1}},
        )
    )
    base = wander_avoid_chromosome(spec)
    rng = np.random.default_rng(0)
    poses, frames = [], []
    for _ in range(individuals):
        trace = replay(spec, base + rng.normal(0.0, 0.01, size=base.shape), 1000)
        for c in range(trace.poses.shape[0]):
            n = int((trace.active[c] >= 0).sum())
            poses.append(trace.poses[c, 1 : n + 1])
            frames.append(np.arange(1, n + 1))
    at = np.ascontiguousarray(np.concatenate(poses))
    frame = np.concatenate(frames).astype(np.int64)
    geometry = world_for(spec).geometry
    movers = trajectory(spec, 1000)
    out: dict[str, Any] = {"benchmark": "sense_cost", "calls": len(at)}
    for mode, name in (
        (0, "kernel_1_sense"),
        (1, "kernel_2_sense_v2"),
        (3, "kernel_2_sense_arena"),
        (2, "contact_only"),
    ):
        _calls(at[:10], frame[:10], geometry, movers, mode)
        best = math.inf
        for _ in range(repeats):
            c0 = time.process_time()
            total, reading = _calls(at, frame, geometry, movers, mode)
            best = min(best, time.process_time() - c0)
        out[name] = {"ns_per_call": best / len(at) * 1e9, "readings_sum": total}
        out["reading_share"] = reading / len(at) if mode == 0 else out.get("reading_share")
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--individuals", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = measure(args.individuals, args.repeats)
    print(json.dumps(figures, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
