"""The core's measured float64 peak with numba: `python benchmarks/fma_peak.py [--json]`.

A loop of independent fused multiply-adds over 256 accumulators (enough to cover the FMA
latency on every port), compiled with contraction allowed so that LLVM emits packed FMA
instructions (AVX-512 zmm where the CPU has it). It counts 2 floating-point operations per
FMA and reports the best of --repeats runs by process CPU time, so other load on a shared
machine disturbs it less. The simulator itself is compiled without fast-math (its results
must not depend on contraction), so this is the ceiling, not what its code can reach.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import time
from typing import Any

import numpy as np
from numba import njit

ACCUMULATORS = 256


@njit(fastmath={"contract"}, cache=False)
def _fma_loop(acc: np.ndarray, a: float, b: float, rounds: int) -> None:
    for _ in range(rounds):
        for i in range(ACCUMULATORS):
            acc[i] = acc[i] * a + b


def measure(rounds: int = 4_000_000, repeats: int = 5) -> dict[str, Any]:
    """GFLOP/s of one thread, best of repeats; which packed FMA instructions it ran."""
    acc = np.ones(ACCUMULATORS)
    _fma_loop(acc, 0.999999, 1e-7, 1)
    best = np.inf
    for _ in range(repeats):
        acc[:] = 1.0
        c0 = time.process_time()
        _fma_loop(acc, 0.999999, 1e-7, rounds)
        best = min(best, time.process_time() - c0)
    flops = 2.0 * ACCUMULATORS * rounds
    asm = _fma_loop.inspect_asm(_fma_loop.signatures[0])
    registers = sorted(set(re.findall(r"vfmadd\w*pd\s+[^\n]*%(zmm|ymm|xmm)", asm)))
    gflops = flops / best / 1e9
    return {
        "benchmark": "fma_peak",
        "gflop_per_cpu_s": gflops,
        "cpu_s": best,
        "flops": flops,
        "fma_registers": registers,
        "float64_lanes": 8 if "zmm" in registers else 4 if "ymm" in registers else 1,
        "gflop_per_cpu_s_per_lane": gflops
        / (8 if "zmm" in registers else 4 if "ymm" in registers else 1),
        "machine_cores": os.cpu_count(),
        "python": platform.python_version(),
    }


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = measure(args.rounds, args.repeats)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>26}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
