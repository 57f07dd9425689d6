"""Where a benchmark's CPU time goes, by compiled function: `python benchmarks/jit_profile.py
evaluate|sim [--kernel 2] [--repeats 20] [--hot N] [--listing FILE] [--json]`.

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
import ctypes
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
    # Each function's machine code (up to the next one's start), for `--hot`'s disassembly.
    found.sort()
    # The last one's end is not known: its first 4 KiB (numba's functions here are larger,
    # and JIT memory is mapped in larger blocks, so the read stays within it).
    ends = [address for address, _ in found[1:]] + [found[-1][0] + 4096]
    code = {}
    for (address, name), end in zip(found, ends, strict=True):
        code[name] = ctypes.string_at(address, min(end - address, 1 << 20)).hex()
    with open(symbols, "w") as out:
        json.dump({"functions": found, "code": code}, out)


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


def profile(
    what: str, kernel: int, repeats: int, hot: int = 0, listing: str = ""
) -> dict[str, Any]:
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
            dumped = json.load(f)
        table = sorted((a, n) for a, n in dumped["functions"])
        addresses = [a for a, _ in table]
        counts: collections.Counter[str] = collections.Counter()
        at: collections.Counter[tuple[str, int]] = collections.Counter()
        for line in script.splitlines():
            fields = line.split()
            if not fields:
                continue
            ip = int(fields[0], 16)
            i = bisect.bisect_right(addresses, ip) - 1
            if "libm" in line:
                # perf names these itself; libm may lie within reach of a JIT function below
                # it (numba's runtime), which the nearest-address rule would credit.
                counts[fields[1]] += 1
            elif i >= 0 and ip - addresses[i] < 0x100000:
                counts[_short(table[i][1])] += 1
                at[table[i][1], ip - addresses[i]] += 1
            elif "NRT_" in line:
                counts[fields[1]] += 1
        total = sum(counts.values())
        figures: dict[str, Any] = {
            "benchmark": "jit_profile",
            "of": what,
            "kernel": kernel,
            "samples": total,
            "share": {name: n / total for name, n in counts.most_common(12)},
        }
        if hot or listing:
            text = _disassemble(at, dumped["code"], scratch)
            figures["hot"] = [
                {
                    "share": n / total,
                    "function": _short(name),
                    "offset": offset,
                    "instruction": text[name].get(offset, "?"),
                }
                for (name, offset), n in at.most_common(hot)
            ]
        if listing:
            # The most sampled function's disassembly, each instruction with its samples.
            top = max(text, key=lambda name: sum(n for (f, _), n in at.items() if f == name))
            with open(listing, "w") as out:
                for offset, instruction in sorted(text[top].items()):
                    out.write(f"{at[top, offset]:6d} {offset:6x}  {instruction}\n")
    return figures


def _disassemble(
    at: collections.Counter[tuple[str, int]], code: dict[str, str], scratch: str
) -> dict[str, dict[int, str]]:
    """Per sampled function, its instructions by offset (objdump on its bytes)."""
    text: dict[str, dict[int, str]] = {}
    for name in {name for name, _ in at}:
        raw = os.path.join(scratch, "code.bin")
        with open(raw, "wb") as f:
            f.write(bytes.fromhex(code[name]))
        listing = subprocess.run(
            ["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", "--no-show-raw-insn", raw],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        lines = {}
        for row in listing.splitlines():
            offset, colon, instruction = row.partition(":")
            offset = offset.strip()
            if colon and offset and all(c in "0123456789abcdef" for c in offset):
                lines[int(offset, 16)] = " ".join(instruction.split())
        text[name] = lines
    return text


def main(argv: list[str]) -> int:
    if argv and argv[0] == "--child":
        _child(argv[1], int(argv[2]), int(argv[3]), argv[4])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("evaluate", "sim"))
    parser.add_argument("--kernel", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(
        "--hot", type=int, default=0, help="also list the N most sampled instructions"
    )
    parser.add_argument(
        "--listing",
        default="",
        help="write the most sampled function's disassembly, with samples per instruction",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = profile(args.what, args.kernel, args.repeats, args.hot, args.listing)
    print(json.dumps(figures, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
