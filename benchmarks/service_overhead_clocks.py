"""The clocks `service_overhead.py` keeps while the service runs: when each generation's jobs
were submitted and their results stored, the cumulative CPU clocks (coordinator, workers,
Redis, the machine) sampled as chosen generations end, and the coordinator's garbage
collections."""

from __future__ import annotations

import gc
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from redis import Redis

from benchmarks.service_cpu import machine_cpu_s, process_cpu_s, redis_cpu_s
from server.execution.messages import EvaluationJob


@dataclass
class Sample:
    """Cumulative clocks at one instant (seconds)."""

    wall: float
    coordinator_cpu: float
    workers_cpu: float
    redis_cpu: float
    machine_busy: float
    machine_idle: float


@dataclass
class Recorder:
    """Timestamps of the coordinator's events, and clock samples at chosen generations' ends."""

    worker_pids: list[int]
    redis: Redis
    sample_at: set[int]
    submitted: dict[int, list[float]] = field(default_factory=lambda: defaultdict(list))
    stored: dict[int, list[float]] = field(default_factory=lambda: defaultdict(list))
    samples: dict[int, Sample] = field(default_factory=dict)

    def __call__(self, name: str, job: EvaluationJob) -> None:
        now = time.perf_counter()
        g = job.generation
        if name == "submitted":
            self.submitted[g].append(now)
            return
        self.stored[g].append(now)
        if g in self.sample_at and len(self.stored[g]) == len(self.submitted[g]):
            self.samples[g] = self.sample(now)

    def sample(self, wall: float) -> Sample:
        busy, idle = machine_cpu_s()
        return Sample(
            wall=wall,
            coordinator_cpu=time.process_time(),
            workers_cpu=sum(process_cpu_s(pid) for pid in self.worker_pids),
            redis_cpu=redis_cpu_s(self.redis),
            machine_busy=busy,
            machine_idle=idle,
        )

    def end(self, g: int) -> float:
        return max(self.stored[g])


class GarbageCollections:
    """Times this process's garbage collections while the block runs (gc.callbacks)."""

    def __init__(self) -> None:
        self.durations: list[float] = []
        self._started = 0.0

    def _callback(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._started = time.perf_counter()
        else:
            self.durations.append(time.perf_counter() - self._started)

    def __enter__(self) -> GarbageCollections:
        gc.callbacks.append(self._callback)
        return self

    def __exit__(self, *exc: object) -> None:
        gc.callbacks.remove(self._callback)

    def figures(self) -> dict[str, Any]:
        return {
            "collections": len(self.durations),
            "total_ms": 1000 * sum(self.durations),
            "longest_ms": 1000 * max(self.durations, default=0.0),
        }
