"""Kernel 2's sensing (`sense_v2`) reads what kernel 1's `sense` reads, to rounding, and
touches what it touches, over robots near walls, pillars and moving obstacles; the step
loops' `sense_arena` does no reference counting."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
from numba import njit

from core.sim import sensors2
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.sensors import scratch_size, sense
from core.sim.sensors2 import N_WORK_ROWS, ray_table, sense_v2
from core.sim.world import World


def test_sense_v2_agrees_with_sense_everywhere_in_the_default_arena() -> None:
    world = World.build()
    geometry = world.geometry
    movers = moving_obstacle_trajectory(world, 3, 50, len(world.arena.moving_starts))
    rng = np.random.default_rng(7)
    near = np.empty(scratch_size(geometry, movers.shape[1]), dtype=np.int64)
    table = ray_table(geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    one = np.zeros(8)
    two = np.zeros(8)
    seen = 0
    touched = 0
    for _ in range(4000):
        x, y = rng.uniform(0.0, 1.0, size=2)
        heading = rng.uniform(-math.pi, math.pi)
        c, s = math.cos(heading), math.sin(heading)
        frame = int(rng.integers(0, 51))
        hit_one = sense(x, y, c, s, 8, geometry, movers, frame, movers.shape[1], -1, one, near)
        hit_two = sense_v2(
            x, y, c, s, 8, geometry, movers, frame, movers.shape[1], two, near, table, work
        )
        assert hit_two == hit_one
        np.testing.assert_allclose(two, one, rtol=0.0, atol=1e-12)
        seen += bool(one.any())
        touched += hit_one != 0
    assert seen > 1000 and touched > 100  # walls, obstacles and contacts were all exercised


@pytest.fixture(scope="module")
def fresh_sense_arena() -> Any:
    """A fresh compilation of `sense_arena`, called once (inspection is disabled for
    cached code)."""
    fresh = njit(cache=False, error_model="numpy")(sensors2.sense_arena.py_func)
    world = World.build()
    movers = moving_obstacle_trajectory(world, 3, 2, len(world.arena.moving_starts))
    table = ray_table(world.geometry)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    near = np.empty(scratch_size(world.geometry, movers.shape[1]), dtype=np.int64)
    out = np.zeros(8)
    args = (0.1, 0.1, 1.0, 0.0, 8, *sensors2.arena(world.geometry))
    hit = fresh(*args, movers, 0, movers.shape[1], out, near, table, work)
    assert hit == sensors2.sense_v2(
        0.1, 0.1, 1.0, 0.0, 8, world.geometry, movers, 0, movers.shape[1], out, near, table, work
    )
    return fresh


def test_sense_arena_counts_no_references(fresh_sense_arena: Any) -> None:
    fresh = fresh_sense_arena
    llvm_ir = fresh.inspect_llvm(fresh.signatures[0])
    # the native function (its Python and C wrappers are `cpython.` and `cfunc.` symbols)
    native = [
        body
        for body in llvm_ir.split("\ndefine ")
        if re.search(r"@_ZN(?!7cpython)[\w.]*sense_arena\w*\(", body.split("\n", 1)[0])
    ]
    assert len(native) == 1
    assert "NRT_incref" in llvm_ir or "NRT_decref" in llvm_ir  # the wrappers still count
    assert native[0].count("@NRT_incref(") == 0
    assert native[0].count("@NRT_decref(") == 0


def test_sense_arena_keeps_the_nearest_hits_without_masked_stores(fresh_sense_arena: Any) -> None:
    # Updated in place, the per-ray "nearest = hit if closer else nearest" compiles to
    # vmaskmovpd, microcoded on AMD's cores (the most sampled instruction on a Zen 3); between
    # two rows it is a blend and a store. On a CPU without AVX there is no masked store to
    # fall back to; the loops must still be packed there.
    asm = fresh_sense_arena.inspect_asm(fresh_sense_arena.signatures[0])
    assert "mulpd" in asm  # the ray loops are vectorised (packed doubles)
    assert "vmaskmov" not in asm and "vpmaskmov" not in asm
