"""`study_throughput.py`'s figures from a run's clocks: its throughput against the reference
and the other ratios, how the workers' main threads spent their time, and where the cores'
time went."""

from __future__ import annotations

from typing import Any

WORKERS = 2  # every run's: two embedded processes or two `umevo worker` processes


def ratios(run: dict[str, Any], reference: float, bench_per_cpu_s: float) -> dict[str, float]:
    """The run's throughput against the reference (2 x bench), against what the cores other
    processes left could give, its evaluation's own speed against the bench's (per CPU
    second), and what it would be had its workers never waited for a core (their wall time
    then only computing and waiting for work)."""
    cores = run["core_s"]
    throughput = run["robot_steps"] / run["wall_s"]
    available_s = WORKERS * run["wall_s"] - cores["other processes"]
    workers = run["workers_s"]
    unhindered_wall_s = (workers["computing"] + workers["waiting for work"]) / WORKERS
    return {
        "robot_steps_per_s": throughput,
        "ratio": throughput / reference,
        "ratio_of_available_cores": run["robot_steps"] / (available_s * bench_per_cpu_s),
        "evaluation_speed_of_bench": run["robot_steps"] / cores["evaluation"] / bench_per_cpu_s,
        "ratio_without_waiting_for_a_core": run["robot_steps"]
        / unhindered_wall_s
        / (WORKERS * bench_per_cpu_s),
    }


def worker_time(wall_s: float, workers: int, run_s: float, runqueue_s: float) -> dict[str, float]:
    """How the workers' main threads spent ``workers`` x ``wall_s`` (s): computing, runnable
    but waiting for a core (the machine's other load), and blocked: waiting for work."""
    return {
        "computing": run_s,
        "waiting for a core": runqueue_s,
        "waiting for work": max(0.0, workers * wall_s - run_s - runqueue_s),
    }


def core_seconds(
    wall_s: float,
    cores: int,
    evaluation_s: float,
    workers_s: float,
    coordinator_s: float,
    redis_s: float,
    machine_busy_s: float,
    machine_idle_s: float,
) -> dict[str, float]:
    """Where ``cores`` x ``wall_s`` went (core-seconds): our processes' parts, the rest of
    the machine's busy time (other processes) and its idle time, scaled to add up exactly
    to cores x wall (/proc/stat counts in clock ticks)."""
    ours = workers_s + coordinator_s + redis_s
    parts = {
        "evaluation": evaluation_s,
        "workers beyond evaluation": workers_s - evaluation_s,
        "coordinator": coordinator_s,
        "redis": redis_s,
        "other processes": max(0.0, machine_busy_s - ours),
        "idle": machine_idle_s,
    }
    total = sum(parts.values())
    scale = cores * wall_s / total if total > 0 else 1.0
    return {name: value * scale for name, value in parts.items()}
