"""The core's measured float64 peak with numba: `python benchmarks/fma_peak.py [--json]`.

Loops of independent fused multiply-adds over a block of accumulators, compiled with
contraction allowed so that LLVM emits packed FMA instructions (AVX-512 zmm where the CPU has
it), one loop per block size (`BLOCKS`), the best reported. Only a block that fits the vector
registers runs at the peak: then LLVM keeps it in registers across the rounds and packs its
FMAs with its SLP vectorizer, which numba leaves off unless ``NUMBA_SLP_VECTORIZE=1``, so this
script sets that before importing numba (the simulator is compiled without it). A larger
block is loaded and stored every round and measures the store port instead: 256
accumulators gave 97 GFLOP/s on a Zen 5 with AVX-512 (two 512-bit stores a cycle) but 17 on
this Zen 3 (one 256-bit store a cycle), whose peak (two 256-bit FMA pipes) is ~50.
It counts 2 floating-point operations per FMA and reports the best of --repeats runs by
process CPU time, so other load on a shared machine disturbs it less. The simulator itself is
compiled without fast-math (its results must not depend on contraction), so this is the
ceiling, not what its code can reach.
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

os.environ["NUMBA_SLP_VECTORIZE"] = "1"  # before numba reads its configuration

import numpy as np
from numba import njit

#: Accumulators per loop: 16 to 48 fit AVX2's 16 ymm registers, up to 128 AVX-512's 32 zmm.
BLOCKS = (16, 32, 48, 64, 128, 256)
#: FMAs per block and run (rounds x block), the same for every block.
FMAS = 1_024_000_000


def _fma_loop(block: int) -> Any:
    @njit(fastmath={"contract"}, cache=False)
    def loop(acc: np.ndarray, a: float, b: float, rounds: int) -> None:
        for _ in range(rounds):
            for i in range(block):
                acc[i] = acc[i] * a + b

    return loop


def _block_peak(block: int, fmas: int, repeats: int) -> tuple[float, list[str]]:
    """GFLOP/s of one thread on one block size, best of repeats, and its FMA registers."""
    loop = _fma_loop(block)
    acc = np.ones(block)
    loop(acc, 0.999999, 1e-7, 1)
    rounds = max(1, fmas // block)
    best = np.inf
    for _ in range(repeats):
        acc[:] = 1.0
        c0 = time.process_time()
        loop(acc, 0.999999, 1e-7, rounds)
        best = min(best, time.process_time() - c0)
    asm = loop.inspect_asm(loop.signatures[0])
    registers = sorted(set(re.findall(r"vfmadd\w*pd\s+[^\n]*%(zmm|ymm|xmm)", asm)))
    return 2.0 * block * rounds / best / 1e9, registers


def measure(fmas: int = FMAS, repeats: int = 5) -> dict[str, Any]:
    """The best GFLOP/s of one thread over the block sizes; which packed FMAs it ran."""
    by_block = {block: _block_peak(block, fmas, repeats) for block in BLOCKS}
    best_block = max(by_block, key=lambda block: by_block[block][0])
    gflops, registers = by_block[best_block]
    lanes = 8 if "zmm" in registers else 4 if "ymm" in registers else 1
    return {
        "benchmark": "fma_peak",
        "gflop_per_cpu_s": gflops,
        "best_block": best_block,
        "gflop_per_cpu_s_by_block": {str(b): round(g, 2) for b, (g, _) in by_block.items()},
        "fmas_per_block": fmas,
        "fma_registers": registers,
        "float64_lanes": lanes,
        "gflop_per_cpu_s_per_lane": gflops / lanes,
        "machine_cores": os.cpu_count(),
        "python": platform.python_version(),
    }


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmas", type=int, default=FMAS, help="FMAs per block and run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = measure(args.fmas, args.repeats)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>26}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
