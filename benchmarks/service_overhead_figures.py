"""`service_overhead.py`'s figures from a recorded run: each window generation's serial CPU
time in one process (every fitness checked against the service's), and per window the
parallel efficiencies, the gaps between generations, the overhead per job, the spread of the
individuals' work, and where the cores' time went."""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from benchmarks.service_cpu import executed_robot_steps
from benchmarks.service_overhead_clocks import Recorder
from core.evaluation.evaluate import evaluate
from core.spec import ExperimentSpec

TARGET_EFFICIENCY = 0.9
TARGET_BETWEEN_MS = 50.0


def service_per_generation(
    share: dict[str, float], generations: int, jobs: int
) -> dict[str, float]:
    """`service_share`'s figures, with each CPU time also in ms per generation and per job."""
    out = dict(share)
    for name, seconds in share.items():
        if name.endswith("_cpu_s"):
            stem = name.removesuffix("_cpu_s")
            out[f"{stem}_ms_per_generation"] = 1000 * seconds / generations
            out[f"{stem}_ms_per_job"] = 1000 * seconds / jobs
    return out


def robot_life(termination: dict[str, Any] | None, spec: ExperimentSpec) -> float:
    """Mean steps its robots lived (a survivor's step is -1: it lived all of them)."""
    steps = [] if termination is None else termination["step"]
    return float(np.mean([spec.evaluation.steps if s < 0 else s for s in steps]))


def individual_work(termination: dict[str, Any] | None, spec: ExperimentSpec) -> float:
    """Robot-steps one individual's copies executed: its share of a generation's work."""
    steps = [] if termination is None else termination["step"]
    return float(executed_robot_steps(spec.evaluation.steps, steps))


def _cv(values: np.ndarray) -> float:
    return float(np.std(values) / np.mean(values))


def measure_serial_times(
    spec: ExperimentSpec,
    populations: dict[int, tuple[np.ndarray, np.ndarray, int, float, np.ndarray]],
    windows: dict[str, tuple[int, int]],
    repeats: int,
) -> dict[int, float]:
    """Best-of-`repeats` CPU time of evaluating each window generation in this process (one
    thread), with every fitness checked bit for bit against what the service stored."""
    evaluate(spec, populations[1][0][:1], 0)  # load the compiled kernels first
    times: dict[int, float] = {}
    for a, b in windows.values():
        for g in range(a, b + 1):
            chromosomes, stored, seed, *_ = populations[g]
            best = np.inf
            for _ in range(max(1, repeats)):
                t0 = time.process_time()  # CPU time: what other processes take is not counted
                result = evaluate(spec, chromosomes, seed)
                best = min(best, time.process_time() - t0)
                assert result.fitness.tobytes() == stored.tobytes(), f"generation {g} differs"
            times[g] = best
    return times


def window_figures(
    rec: Recorder,
    serial_times: dict[int, float],
    populations: dict[int, tuple[np.ndarray, np.ndarray, int, float, np.ndarray]],
    a: int,
    b: int,
    workers: int,
) -> dict[str, Any]:
    """The figures of the window of generations ``a``..``b`` run on ``workers`` workers."""
    n = b - a + 1
    serial = sum(serial_times[g] for g in range(a, b + 1))
    wall = rec.end(b) - rec.end(a - 1)
    inside = sum(rec.end(g) - min(rec.submitted[g]) for g in range(a, b + 1))
    between = [1000 * (min(rec.submitted[g]) - rec.end(g - 1)) for g in range(a, b + 1)]
    jobs = sum(len(rec.submitted[g]) for g in range(a, b + 1))
    efficiency = serial / (workers * wall)
    per_generation = [
        serial_times[g] / (workers * (rec.end(g) - rec.end(g - 1))) for g in range(a, b + 1)
    ]
    out: dict[str, Any] = {
        "generations": [a, b],
        "mean_robot_life_steps": float(np.mean([populations[g][3] for g in range(a, b + 1)])),
        # The spread of the individuals' work (robot-steps executed), mean over the window's
        # generations: how uneven equal-sized batches are (the scaling model's stragglers).
        "individual_work_cv": float(np.mean([_cv(populations[g][4]) for g in range(a, b + 1)])),
        "serial_s_per_generation": serial / n,
        "wall_s_per_generation": wall / n,
        "parallel_efficiency": efficiency,
        "parallel_efficiency_within_generations": serial / (workers * inside),
        "parallel_efficiency_median_generation": float(np.median(per_generation)),
        "between_generations_ms_mean": float(np.mean(between)),
        "between_generations_ms_max": float(np.max(between)),
        "jobs_per_generation": jobs / n,
        "overhead_ms_per_job": 1000 * (workers * wall - serial) / jobs,
        "targets_met": bool(efficiency >= TARGET_EFFICIENCY and max(between) < TARGET_BETWEEN_MS),
    }
    start, end = rec.samples.get(a - 1), rec.samples.get(b)
    if start is not None and end is not None:
        cores = os.cpu_count() or 1

        def per_gen_ms(seconds: float) -> float:
            return 1000 * seconds / n

        workers_cpu = end.workers_cpu - start.workers_cpu
        coordinator = end.coordinator_cpu - start.coordinator_cpu
        redis_cpu = end.redis_cpu - start.redis_cpu
        busy = end.machine_busy - start.machine_busy
        out["cores_ms_per_generation"] = {
            "capacity (cores x wall)": per_gen_ms(cores * (end.wall - start.wall)),
            "serial evaluation (useful)": per_gen_ms(serial),
            "workers beyond serial": per_gen_ms(workers_cpu - serial),
            "coordinator": per_gen_ms(coordinator),
            "redis": per_gen_ms(redis_cpu),
            "other processes": per_gen_ms(busy - workers_cpu - coordinator - redis_cpu),
            "idle": per_gen_ms(end.machine_idle - start.machine_idle),
        }
        out["worker_cpu_beyond_serial_ms_per_job"] = 1000 * (workers_cpu - serial) / jobs
        # What the efficiency would be had the service had the machine to itself (roughly:
        # other processes also preempt workers unevenly).
        available = cores * (end.wall - start.wall) - (busy - workers_cpu - coordinator - redis_cpu)
        out["parallel_efficiency_of_available_cores"] = serial / available
    return out
