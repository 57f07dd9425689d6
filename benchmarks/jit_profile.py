"""Where a benchmark's CPU time goes, by compiled function: `python benchmarks/jit_profile.py
evaluate|sim [--kernel 2] [--repeats 20] [--json]`.

`perf record` sees numba's functions only as addresses ([JIT]). This runs the benchmark
(`umevo bench evaluate|sim`) under `perf record` in a child with a fresh numba cache (so the
code is compiled in memory, where its symbols can be looked up), the child writes the address
of every function of the entry point's library, and the samples are counted per function
(each sample goes to the nearest function at or below its address), libm's and numba's
runtime (NRT_incref, NRT_decref) by their own names. Functions numba or LLVM inlined count
in their caller. Needs `perf` and permission to record user space (perf_event_paranoid <= 2).
Compilation is sampled too: use enough repeats that the timed calls dominate.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import json
import os
import subprocess
import sys
import tempfile
from typing import Any


def _child(what: str, kernel: int, repeats: int, symbols: str) -> None:
    from core.evaluation import rollout2
    from core.sim import env_steps
    from server.cli.bench import bench_evaluate, bench_sim

    if what == "evaluate":
        bench_evaluate(repeats=repeats, kernel=kernel)
        entries = [rollout2.rollout_v2]
    else:
        bench_sim(repeats=repeats, kernel=kernel)
        entries = [env_steps._run_wander_and_avoid, env_steps._step_all]
    found = []
    for entry in entries:
        for result in entry.overloads.values():
            library = result.library
            for function in library._final_module.functions:  # numba internals, not API
                if not function.is_declaration:
                    address = library._codegen._engine.get_function_address(function.name)
                    if address:
                        found.append((address, function.name))
    with open(symbols, "w") as out:
        json.dump(found, out)


def _short(name: str) -> str:
    """A mangled numba name (_ZN 4core 3sim ... B...) as its last two components."""
    at = name.find("_ZN")
    words = []
    i = at + 3 if at >= 0 else len(name)
    while i < len(name) and name[i].isdigit():
        j = i
        while name[j].isdigit():
            j += 1
        words.append(name[j : j + int(name[i:j])])
        i = j + int(name[i:j])
    return ".".join(words[-2:]) if words else name[:60]


def profile(what: str, kernel: int, repeats: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as scratch:
        symbols = os.path.join(scratch, "symbols.json")
        data = os.path.join(scratch, "perf.data")
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(scratch, "numba"))
        args = [sys.executable, __file__, "--child", what, str(kernel), str(repeats), symbols]
        subprocess.run(
            ["perf", "record", "-q", "-F", "5000", "-o", data, *args], env=env, check=True
        )
        script = subprocess.run(
            ["perf", "script", "-i", data, "-F", "ip,sym,dso"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        with open(symbols) as f:
            table = sorted((a, n) for a, n in json.load(f))
    addresses = [a for a, _ in table]
    counts: collections.Counter[str] = collections.Counter()
    for line in script.splitlines():
        fields = line.split()
        if not fields:
            continue
        ip = int(fields[0], 16)
        i = bisect.bisect_right(addresses, ip) - 1
        if i >= 0 and ip - addresses[i] < 0x100000:
            counts[_short(table[i][1])] += 1
        elif "libm" in line or "NRT_" in line:
            counts[fields[1]] += 1
    total = sum(counts.values())
    return {
        "benchmark": "jit_profile",
        "of": what,
        "kernel": kernel,
        "samples": total,
        "share": {name: n / total for name, n in counts.most_common(12)},
    }


def main(argv: list[str]) -> int:
    if argv and argv[0] == "--child":
        _child(argv[1], int(argv[2]), int(argv[3]), argv[4])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("evaluate", "sim"))
    parser.add_argument("--kernel", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = profile(args.what, args.kernel, args.repeats)
    print(json.dumps(figures, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
