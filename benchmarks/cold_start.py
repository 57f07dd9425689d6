"""A new worker's first job: how much of it is numba compiling, with and without a warm cache.

Each repeat runs, in fresh processes and a fresh NUMBA_CACHE_DIR:

- cold: a process evaluates a worker-sized job (half a paper-size generation, 50 x 5 x 2000,
  the moving obstacles included) twice; nothing was compiled before;
- warm-up: a process runs `worker.jobs.warm_up()` into that cache, as the Dockerfile does at
  build time and every `umevo worker` does at start;
- warm: a new process, with the cache the warm-up filled, evaluates the same job twice.

The first job's CPU minus the second's is what the first job pays beyond its work (compiling,
or loading the cache). Cold and warm alternate, so a shared machine's load falls on both.

    PYTHONPATH=$PWD python benchmarks/cold_start.py [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

_JOB = """
import json, time
t0, c0 = time.perf_counter(), time.process_time()
import numpy as np
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
imported = (time.perf_counter() - t0, time.process_time() - c0)
spec = ExperimentSpec()
genes = genome_layout(spec.organiser).n_genes
chromosomes = np.random.default_rng(1).uniform(-1.0, 1.0, (50, genes))
jobs = []
for seed in (11, 12):
    t, c = time.perf_counter(), time.process_time()
    fitness = evaluate(spec, chromosomes, seed).fitness
    jobs.append((time.perf_counter() - t, time.process_time() - c, float(np.sum(fitness))))
print(json.dumps({"import": imported, "jobs": jobs}))
"""

_WARM_UP = """
import time
t, c = time.perf_counter(), time.process_time()
from worker.jobs import warm_up
warm_up()
print(time.perf_counter() - t, time.process_time() - c)
"""


def _python(code: str, cache: str) -> str:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return done.stdout.strip().splitlines()[-1]


def _first_job(cache: str) -> dict[str, Any]:
    out = json.loads(_python(_JOB, cache))
    (first_wall, first_cpu, first_sum), (_, second_cpu, second_sum) = out["jobs"]
    return {
        "fitness_sums": (first_sum, second_sum),
        "import_cpu_s": out["import"][1],
        "first_job_wall_s": first_wall,
        "first_job_cpu_s": first_cpu,
        "steady_job_cpu_s": second_cpu,
        "first_job_extra_cpu_s": first_cpu - second_cpu,
    }


def run(repeats: int) -> dict[str, Any]:
    cold: list[dict[str, Any]] = []
    warm: list[dict[str, Any]] = []
    warm_up_cpu: list[float] = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            cold.append(_first_job(cache))
        with tempfile.TemporaryDirectory() as cache:
            warm_up_cpu.append(float(_python(_WARM_UP, cache).split()[1]))
            warm.append(_first_job(cache))

    def summary(rows: list[dict[str, Any]]) -> dict[str, float]:
        return {key: median(row[key] for row in rows) for key in rows[0] if key != "fitness_sums"}

    return {
        "benchmark": "cold_start",
        "job": "50 x 5 x 2000, default spec",
        "repeats": repeats,
        "cold": summary(cold),
        "warm": summary(warm),
        "warm_up_cpu_s": median(warm_up_cpu),
        # a cache must change no result: every process evaluated the same two jobs
        "same_results": len({tuple(row["fitness_sums"]) for row in cold + warm}) == 1,
        "runs": {"cold": cold, "warm": warm, "warm_up_cpu_s": warm_up_cpu},
        "load_average": os.getloadavg(),
        "time_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run(args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{result['job']}, medians of {args.repeats} (CPU seconds)")
    print("                first job   steady job   first job's extra   import")
    for mode in ("cold", "warm"):
        r = result[mode]
        print(
            f"{mode:14s}  {r['first_job_cpu_s']:9.2f}   {r['steady_job_cpu_s']:10.2f}"
            f"   {r['first_job_extra_cpu_s']:17.2f}   {r['import_cpu_s']:6.2f}"
        )
    print(f"warm-up (build time, once per cache): {result['warm_up_cpu_s']:.2f} s CPU")
    print(f"same results cold and warm: {result['same_results']}")


if __name__ == "__main__":
    main()
