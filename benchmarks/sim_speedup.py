"""The simulator's speed-up over another checkout, measured side by side in one run.

    python benchmarks/sim_speedup.py --baseline DIR [--rounds 4] [--json]

DIR is a checkout of the tree to compare with (e.g. `git worktree add /tmp/base <commit>`).
The workloads of `umevo bench sim` (100 x 5 robots, 2000 steps, the wander-and-avoid
controller stepping the vector env from Python) and `umevo bench evaluate` (a 100 x 5 x 2000
generation with the organiser in the loop) run in fresh processes, alternating between this
tree and DIR, ``--rounds`` times each; each process keeps the best of its repeats. The figure
is executed robot-steps per CPU second (`time.process_time`), which a shared machine's other
load disturbs far less than wall time; the best over the rounds is kept per tree, and the
ratio is this tree's over DIR's. The same workload must give the same robot-steps and the same
fitness in both trees (the speed-ups change no result bit): a difference is reported. As
in `umevo bench`, each repeat is a new seed, so the first `evaluate` of each computes its
generation's moving obstacles (and `bench sim`'s reset) inside the timing.
Numba's caches must be warm in both trees (run each `umevo bench` once); the cold start is
`umevo bench`'s cold_start_s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parents[1]
TARGET_ROBOT_STEPS_PER_S = 3.0e6  # issue 13, target 3, for both workloads


def _sim(repeats: int) -> dict[str, Any]:
    from core.sim.controllers import wander_and_avoid
    from core.sim.env import KheperaVectorEnv
    from core.sim.world import World

    world = World.build()
    n, steps = 500, 2000
    cruise = np.repeat(np.linspace(0.1, 0.2, 100), 5)
    refs = np.zeros((n, 2))
    best, executed, check = np.inf, 0, 0.0
    for repeat in range(repeats):
        env = KheperaVectorEnv(world, 100, 5, steps, battery_life_s=1e6)
        env.reset(seed=repeat)  # compiles or loads the kernels outside the timing
        t0 = time.process_time()
        obs = env.reset(seed=repeat)
        alive = 0
        for _ in range(steps):
            alive += int(n - np.count_nonzero(obs.terminated))
            obs = env.step(wander_and_avoid(obs.sensors, cruise, refs))
        cpu = time.process_time() - t0
        check += float(obs.poses.sum())
        if cpu / alive < best / max(executed, 1):
            best, executed = cpu, alive
    return {"cpu_s": best, "robot_steps": executed, "check": check}


def _evaluate(repeats: int) -> dict[str, Any]:
    from core.evaluation.evaluate import evaluate
    from core.evaluation.organiser import genome_layout
    from core.spec import ExperimentSpec
    from server.cli.bench import wander_avoid_chromosome

    spec = ExperimentSpec.model_validate(
        {"evaluation": {"copies": 5, "steps": 2000, "battery_life_s": 1e6}}
    )
    base = wander_avoid_chromosome(spec)
    evaluate(spec, base[None, :], 0)
    rng = np.random.default_rng(0)
    chromosomes = base + rng.normal(0.0, 0.01, size=(100, genome_layout(spec.organiser).n_genes))
    best, executed, check = np.inf, 0, 0.0
    for repeat in range(repeats):  # as `umevo bench evaluate`: a new generation seed each
        t0 = time.process_time()
        result = evaluate(spec, chromosomes, 1000 + repeat)
        cpu = time.process_time() - t0
        alive = int(np.where(result.termination_step < 0, 2000, result.termination_step).sum())
        check += float(result.fitness.sum())
        if cpu / alive < best / max(executed, 1):
            best, executed = cpu, alive
    return {"cpu_s": best, "robot_steps": executed, "check": check}


def _measure(tree: Path, workload: str, repeats: int) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = (
        f"import sys, json; sys.path.insert(0, {str(HERE / 'benchmarks')!r}); "
        f"import sim_speedup as b; print(json.dumps(b._{workload}({repeats})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=tree, capture_output=True, text=True
    )
    if out.returncode != 0:
        raise SystemExit(f"{workload} failed in {tree}:\n{out.stderr[-2000:]}")
    figures: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return figures


def compare(baseline: Path, rounds: int, repeats: int) -> dict[str, Any]:
    report: dict[str, Any] = {"baseline": str(baseline), "tree": str(HERE), "rounds": rounds}
    for workload in ("sim", "evaluate"):
        runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "tree": []}
        for _ in range(rounds):
            for name, tree in (("baseline", baseline), ("tree", HERE)):
                runs[name].append(_measure(tree, workload, repeats))
        row: dict[str, Any] = {}
        for name, results in runs.items():
            best = min(results, key=lambda r: r["cpu_s"] / r["robot_steps"])
            row[name] = {
                "robot_steps_per_cpu_s": best["robot_steps"] / best["cpu_s"],
                "cpu_s": best["cpu_s"],
                "robot_steps": best["robot_steps"],
                "all_robot_steps_per_cpu_s": [r["robot_steps"] / r["cpu_s"] for r in results],
            }
        checks = {r["check"] for rs in runs.values() for r in rs}
        row["speedup"] = (
            row["tree"]["robot_steps_per_cpu_s"] / row["baseline"]["robot_steps_per_cpu_s"]
        )
        row["meets_target"] = row["tree"]["robot_steps_per_cpu_s"] >= TARGET_ROBOT_STEPS_PER_S
        row["same_results"] = len(checks) == 1
        report[workload] = row
    report["target_robot_steps_per_s"] = TARGET_ROBOT_STEPS_PER_S
    report["load_average"] = os.getloadavg()
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="checkout to compare with")
    parser.add_argument("--rounds", type=int, default=4, help="alternations (default 4)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per process (3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    report = compare(args.baseline.resolve(), args.rounds, args.repeats)
    if args.json:
        print(json.dumps(report))
        return 0
    for workload in ("sim", "evaluate"):
        row = report[workload]
        print(
            f"{workload:>9}: {row['baseline']['robot_steps_per_cpu_s'] / 1e6:.2f} M -> "
            f"{row['tree']['robot_steps_per_cpu_s'] / 1e6:.2f} M robot-steps per CPU second "
            f"(x{row['speedup']:.2f}; target {TARGET_ROBOT_STEPS_PER_S / 1e6:.0f} M "
            f"{'met' if row['meets_target'] else 'not met'})"
            + ("" if row["same_results"] else "; RESULTS DIFFER")
        )
    print(f"load average {report['load_average']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
