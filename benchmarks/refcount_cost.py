"""Reference counting in kernel 2's sensing: `python benchmarks/refcount_cost.py [--json]`.

Numba increments the reference count of every array a function binds (an atomic NRT_incref
call) and decrements it when the array's last use is past (NRT_decref), and its
reference-count pruning pass removes only the pairs it can prove redundant. `sense_v2`
receives the arena as a tuple and unpacks it; `sense_arena`, which the step loops call on the
arena unpacked once, is written so that pruning removes every count (its docstring says how).
This script counts the NRT_incref / NRT_decref call sites left in each one's native function
(numba's `inspect_asm`, freshly compiled) and times `benchmarks/sense_cost.py`'s
sensing calls twice, each in a fresh process with its own numba cache: with the pruning pass
(numba's default) and without it (NUMBA_LLVM_REFPRUNE_PASS=0). Call sites are counted, not
executed calls; the time difference shows what the calls pruning already removes cost, so
what the sites it leaves cost is of the same order (docs/PERFORMANCE.md).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from typing import Any

_CHILD = "--child"


def _native_nrt_calls() -> dict[str, dict[str, int]]:
    """NRT call sites in the native functions (the first in each assembly) of sense_v2 and
    sense_arena."""
    import numpy as np

    from core.evaluation.evaluate import trajectory, world_for
    from core.sim.sensors import scratch_size
    from core.sim.sensors2 import N_WORK_ROWS, arena, ray_table, sense_arena, sense_v2
    from core.spec import ExperimentSpec

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 5, "steps": 50}})
    geometry = world_for(spec).geometry
    movers = trajectory(spec, 1)
    table = ray_table(geometry)
    near = np.empty(scratch_size(geometry, movers.shape[1]), dtype=np.int64)
    work = np.zeros((N_WORK_ROWS, table.shape[1]))
    sense_v2(
        0.5, 0.5, 1.0, 0.0, 8, geometry, movers, 0, movers.shape[1], np.zeros(8), near, table, work
    )
    sense_arena(
        0.5,
        0.5,
        1.0,
        0.0,
        8,
        *arena(geometry),
        movers,
        0,
        movers.shape[1],
        np.zeros(8),
        near,
        table,
        work,
    )
    sites = {}
    for label, function in (("sense_v2", sense_v2), ("sense_arena", sense_arena)):
        asm = function.inspect_asm(function.signatures[0])
        native = re.split(r"\n(?=_ZN\w*:\n)", asm)[1]  # the native function; wrappers follow
        native = native.split("\n.Lfunc_end")[0]
        calls = {}
        for name in ("NRT_incref", "NRT_decref"):
            # call sites: a register loaded with the function's address, then `callq *%reg`
            register_calls = 0
            for match in re.finditer(rf"movabsq\s+\${name},\s+(%\w+)", native):
                register = re.escape(match.group(1))
                tail = native[match.end() :]
                reload = re.search(rf"movabsq\s+\$\w+,\s+{register}\b", tail)
                span = tail[: reload.start()] if reload else tail
                register_calls += len(re.findall(rf"callq\s+\*{register}\b", span))
            calls[name] = register_calls
        sites[label] = calls
    return sites


def _child() -> dict[str, Any]:
    from benchmarks.sense_cost import measure

    figures = measure()
    return {
        "sense_v2_ns_per_call": figures["kernel_2_sense_v2"]["ns_per_call"],
        "sense_arena_ns_per_call": figures["kernel_2_sense_arena"]["ns_per_call"],
        "sense_ns_per_call": figures["kernel_1_sense"]["ns_per_call"],
        "native_call_sites": _native_nrt_calls(),
    }


def report() -> dict[str, Any]:
    out: dict[str, Any] = {"benchmark": "refcount_cost"}
    for label, prune in (("pruning", "1"), ("no_pruning", "0")):
        env = dict(
            os.environ,
            NUMBA_LLVM_REFPRUNE_PASS=prune,
            NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="umevo-refcount-"),
        )
        child = subprocess.run(
            [sys.executable, "-m", "benchmarks.refcount_cost", _CHILD],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        )
        out[label] = json.loads(child.stdout.strip().splitlines()[-1])
    return out


if __name__ == "__main__":
    if _CHILD in sys.argv[1:]:
        print(json.dumps(_child()))
    else:
        figures = report()
        print(json.dumps(figures, indent=None if "--json" in sys.argv[1:] else 2))
