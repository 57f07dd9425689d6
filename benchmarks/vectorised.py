"""Which compiled kernels run packed SIMD instructions: `python benchmarks/vectorised.py [--json]`.

Compiles the kernels afresh (numba's cache is pointed at a new temporary folder: cached
code cannot be inspected), evaluates a small generation on each kernel, and counts in each
function's assembly (numba's `inspect_asm`) the packed float64 instructions by register
width: zmm (AVX-512, 8 lanes), ymm (AVX2, 4 lanes), against scalar `sd` ones. A function
whose loop vectorised shows packed instructions; one that stayed scalar shows none.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from typing import Any


def report() -> dict[str, Any]:
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="umevo-vectorised-")
    import numpy as np

    from core.editions import merge_overrides, second_edition_overrides
    from core.evaluation import advance2, rollout, rollout2
    from core.evaluation.evaluate import evaluate
    from core.sim import sensors, sensors2
    from core.spec import ExperimentSpec
    from server.cli.bench import wander_avoid_chromosome

    for kernel in (1, 2):
        spec = ExperimentSpec.model_validate(
            merge_overrides(
                second_edition_overrides(),
                {"evaluation": {"copies": 2, "steps": 50, "kernel": kernel}},
            )
        )
        evaluate(spec, wander_avoid_chromosome(spec)[None].astype(np.float64), 1)
    functions = {
        "kernel 1 rollout": rollout.rollout,
        "kernel 1 sense": sensors.sense,
        "kernel 2 rollout": rollout2.rollout_v2,
        "kernel 2 sense_arena (ray loops written out)": sensors2.sense_arena,
        "kernel 2 advance_robot": advance2.advance_robot,
    }
    out: dict[str, Any] = {}
    for name, function in functions.items():
        asm = "\n".join(function.inspect_asm(sig) for sig in function.signatures)
        out[name] = {
            "packed_zmm": len(re.findall(r"\bv\w+pd\s[^\n]*%zmm", asm)),
            "packed_ymm": len(re.findall(r"\bv\w+pd\s[^\n]*%ymm", asm)),
            "scalar_sd": len(re.findall(r"\bv\w+sd\s", asm)),
        }
    return {"benchmark": "vectorised", "functions": out}


if __name__ == "__main__":
    figures = report()
    if "--json" in sys.argv[1:]:
        print(json.dumps(figures))
    else:
        for name, counts in figures["functions"].items():
            print(f"{name:>28}  {counts}")
