"""Throughput benchmarks of the simulator and of evaluation (`umevo bench sim|evaluate`).

Both measure evaluated robot-steps per second on one core, counting only steps that robots
actually executed (a terminated robot costs nothing and earns nothing). The first call pays
numba's compilation (or loads its cache): that is reported as cold_start_s. Besides wall
time, each reports the CPU time of its best repeat (robot_steps_per_cpu_s), which a shared
machine's other load disturbs less.
"""

from __future__ import annotations

import os
import platform
import time
from typing import Any

import numpy as np

from core.editions import merge_overrides, second_edition_overrides
from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.sim.controllers import wander_and_avoid
from core.sim.env import KheperaVectorEnv
from core.sim.world import World
from core.spec import ExperimentSpec


def _machine() -> dict[str, Any]:
    return {
        "cores": 1,
        "machine_cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def bench_sim(
    individuals: int = 100, copies: int = 5, steps: int = 2000, repeats: int = 3, kernel: int = 2
) -> dict[str, Any]:
    """The bare simulator: default arena and moving obstacles, wander-and-avoid controller.

    kernel 2 senses with kernel 2's `sense_arena` (`KheperaVectorEnv(kernel=2)`) and runs
    each episode in one compiled call (`KheperaVectorEnv.run_wander_and_avoid`); kernel 1
    senses with kernel 1's `sense` and calls `step` from Python each step, as before kernel
    2. robot_steps_per_cpu_s is the repeat with the lowest CPU time per robot-step,
    robot_steps_per_s the one with the lowest wall time (they may differ)."""
    start = time.perf_counter()
    world = World.build()
    warm = KheperaVectorEnv(world, 1, 1, 2, battery_life_s=1e6, kernel=kernel)
    obs = warm.reset(seed=0)
    refs = np.zeros((1, 2))
    warm.step(wander_and_avoid(obs.sensors, np.full(1, 0.2), refs))
    if kernel == 2:
        warm.reset(seed=0)
        warm.run_wander_and_avoid(np.full(1, 0.2), refs)
    cold_start_s = time.perf_counter() - start

    n = individuals * copies
    cruise = np.repeat(np.linspace(0.1, 0.2, individuals), copies)
    refs = np.zeros((n, 2))
    best = np.inf
    best_cpu = np.inf
    executed = 0
    executed_cpu = 0
    survivors = 0.0
    for repeat in range(repeats):
        env = KheperaVectorEnv(world, individuals, copies, steps, battery_life_s=1e6, kernel=kernel)
        t0 = time.perf_counter()
        c0 = time.process_time()
        obs = env.reset(seed=repeat)
        if kernel == 2:
            alive = env.run_wander_and_avoid(cruise, refs)
            obs = env.observation()
        else:
            alive = 0
            for _ in range(steps):
                alive += int(n - np.count_nonzero(obs.terminated))
                obs = env.step(wander_and_avoid(obs.sensors, cruise, refs))
        elapsed = time.perf_counter() - t0
        cpu = time.process_time() - c0
        # Repeats differ in their obstacles (seed = repeat), hence in robot-steps: the CPU
        # figure is the repeat with the lowest CPU time per robot-step, with its own count.
        if cpu / max(alive, 1) < best_cpu / max(executed_cpu, 1):
            best_cpu, executed_cpu = cpu, alive
        if elapsed < best:
            best, executed = elapsed, alive
            survivors = float(np.mean(~obs.terminated))
    return {
        "benchmark": "sim",
        "kernel": kernel,
        "individuals": individuals,
        "copies": copies,
        "steps": steps,
        "robot_steps": executed,
        "alive_share": executed / (n * steps),
        "survivor_share": survivors,
        "wall_s": best,
        "robot_steps_per_s": executed / best,
        "cpu_s": best_cpu,
        "cpu_robot_steps": executed_cpu,
        "robot_steps_per_cpu_s": executed_cpu / best_cpu,
        "cpu_figure": "lowest process CPU time per robot-step over the repeats (cpu_s and "
        "cpu_robot_steps are that repeat's), not the CPU time of the fastest wall-time repeat",
        "cold_start_s": cold_start_s,
        **_machine(),
    }


def wander_avoid_chromosome(spec: ExperimentSpec) -> np.ndarray:
    """A hand-set organiser for the basic quartet: wander (B1.1) unless the six front
    sensors sum above 1/30, then rotate away (B2.1); never scout or charge."""
    layout = genome_layout(spec.organiser)
    genes = np.zeros(layout.n_genes)
    forward = {f"S{k}" for k in range(6)}
    for gene in layout.genes:
        if gene.kind != "coefficient":
            continue
        if gene.monomial == "1":
            genes[gene.index] = {"B1.1": 0.5, "B2.1": 0.45}.get(gene.behaviour, -1.0)
        elif gene.behaviour == "B2.1" and gene.monomial in forward:
            genes[gene.index] = 1.5
    return genes


def bench_evaluate(
    population: int = 100, copies: int = 5, steps: int = 2000, repeats: int = 3, kernel: int = 2
) -> dict[str, Any]:
    """A paper-size generation: `evaluate` with the organiser in the loop, on the kernel
    given (`evaluation.kernel`; kernel 1 runs the second edition's model, kernel 2 the
    default, the third's)."""
    fields: dict[str, Any] = {
        "evaluation": {"copies": copies, "steps": steps, "battery_life_s": 1e6, "kernel": kernel}
    }
    if kernel == 1:
        fields = merge_overrides(second_edition_overrides(), fields)
    spec = ExperimentSpec.model_validate(fields)
    start = time.perf_counter()
    layout = genome_layout(spec.organiser)
    base = wander_avoid_chromosome(spec)
    evaluate(spec, base[None, :], 0)
    cold_start_s = time.perf_counter() - start
    rng = np.random.default_rng(0)
    chromosomes = base + rng.normal(0.0, 0.01, size=(population, layout.n_genes))
    # Each repeat evaluates another generation (its seed), whose robots execute another
    # number of steps: each figure is one repeat's own steps over its own time.
    best_rate = 0.0
    best_cpu_rate = 0.0
    best = best_cpu = np.inf
    executed = executed_cpu = 0
    result = None
    for repeat in range(repeats):
        t0 = time.perf_counter()
        c0 = time.process_time()
        result = evaluate(spec, chromosomes, 1000 + repeat)
        elapsed = max(time.perf_counter() - t0, 1e-9)
        cpu = max(time.process_time() - c0, 1e-9)
        ran = int(np.where(result.termination_step < 0, steps, result.termination_step).sum())
        if ran / elapsed > best_rate:
            best_rate, best, executed = ran / elapsed, elapsed, ran
        if ran / cpu > best_cpu_rate:
            best_cpu_rate, best_cpu, executed_cpu = ran / cpu, cpu, ran
    assert result is not None
    return {
        "benchmark": "evaluate",
        "kernel": kernel,
        "population": population,
        "copies": copies,
        "steps": steps,
        "robot_steps": executed,
        "alive_share": executed / (population * copies * steps),
        "wall_s": best,
        "robot_steps_per_s": best_rate,
        "cpu_s": best_cpu,
        "cpu_robot_steps": executed_cpu,
        "robot_steps_per_cpu_s": best_cpu_rate,
        "cpu_figure": "the repeat with the most robot-steps per CPU second (cpu_s and "
        "cpu_robot_steps are its own); robot_steps and wall_s are the repeat with the most "
        "per wall second; mean_fitness is the last repeat's",
        "cold_start_s": cold_start_s,
        "mean_fitness": float(result.fitness.mean()),
        **_machine(),
    }
