"""What the service costs in CPU beyond the evaluations: shared by `service_overhead.py` and
`study_throughput.py` (and `scaling_costs.py`'s Redis figures).

- `PrivateRedis`: a redis-server of the benchmark's own on a free port, so that Redis's CPU
  (INFO's ``used_cpu_sys`` + ``used_cpu_user``) is the benchmark's alone and not the other
  tests' on a shared server; `start_workers`: the `umevo worker` processes measured, and
  `wait_for_workers` until they have registered.
- the clocks read from /proc and Redis: `process_cpu_s` (one process), `processes_cpu_s`
  (several), `schedstat_s` (main threads on a CPU and waiting for one), `machine_cpu_s` (all
  cores busy and idle), `redis_cpu_s`.
- `executed_robot_steps`: the work an individual's evaluation did, which the CPU is set
  against.
- `EvaluationClock`: an `RQExecutor` that adds up, per generation, the CPU time the workers
  report their evaluations took (``BatchResult.evaluation_cpu_s``: the evaluation thread's
  CPU, the moving obstacles' trajectory left out).
- `service_share`: the three parts of the service's CPU (coordinator, workers beyond their
  evaluations, Redis) and their sum as a share of the evaluation CPU.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from redis import Redis
from rq import Queue

from server.execution.rq_executor import RQExecutor
from server.execution.rq_workers import live_workers
from server.storage import SqlStorage

REPO = Path(__file__).resolve().parents[1]
CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
TARGET_SHARE = 0.05  # issue 13: the service's CPU at most 5 % of the evaluation CPU
DEFAULT_REDIS_URL = os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


def process_cpu_s(pid: int) -> float:
    """User + system CPU of a process and its waited-for children (from /proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(v) for v in fields[11:15]) * CLOCK_TICK_S


def processes_cpu_s(pids: Sequence[int]) -> dict[int, float]:
    """`process_cpu_s` of each of ``pids`` still running."""
    out = {}
    for pid in pids:
        with contextlib.suppress(OSError):
            out[pid] = process_cpu_s(pid)
    return out


def schedstat_s(pids: Sequence[int]) -> tuple[float, float]:
    """Time on a CPU and time runnable on a runqueue of the main threads of ``pids``."""
    run = wait = 0
    for pid in pids:
        with contextlib.suppress(OSError):
            fields = Path(f"/proc/{pid}/schedstat").read_text().split()
            run, wait = run + int(fields[0]), wait + int(fields[1])
    return run / 1e9, wait / 1e9


def machine_cpu_s() -> tuple[float, float]:
    """Busy and idle CPU time of all cores since boot (from /proc/stat)."""
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = values[:8]
    busy = user + nice + system + irq + softirq + steal
    return busy * CLOCK_TICK_S, (idle + iowait) * CLOCK_TICK_S


def redis_cpu_s(connection: Redis) -> float:
    info = connection.info("cpu")
    return float(info["used_cpu_sys"]) + float(info["used_cpu_user"])


def executed_robot_steps(steps: int, termination_steps: Sequence[int]) -> int:
    """Robot-steps one individual's copies executed: a copy stopped at step s ran s steps,
    a survivor (-1) all of them."""
    return sum(steps if s < 0 else s for s in termination_steps)


def service_share(
    evaluation_cpu_s: float,
    coordinator_cpu_s: float,
    workers_cpu_s: float,
    redis_cpu_s: float,
) -> dict[str, float]:
    """The service's CPU in three parts (s), and each and their sum as a share of the
    evaluation CPU. ``workers_cpu_s`` is the workers' whole process CPU; what their
    evaluations took is taken out of it."""
    if not evaluation_cpu_s > 0:
        raise ValueError(f"evaluation_cpu_s={evaluation_cpu_s!r} must be positive")
    parts = {
        "coordinator": coordinator_cpu_s,
        "workers_beyond_evaluation": workers_cpu_s - evaluation_cpu_s,
        "redis": redis_cpu_s,
    }
    out: dict[str, float] = {"evaluation_cpu_s": evaluation_cpu_s}
    for name, seconds in parts.items():
        out[f"{name}_cpu_s"] = seconds
        out[f"{name}_share"] = seconds / evaluation_cpu_s
    out["service_cpu_s"] = sum(parts.values())
    out["service_share"] = out["service_cpu_s"] / evaluation_cpu_s
    return out


class EvaluationClock(RQExecutor):
    """An `RQExecutor` that sums the evaluation CPU the results it delivers report, by
    (experiment, generation), and counts them."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.evaluation_cpu_s: dict[tuple[str, int], float] = defaultdict(float)
        self.results: dict[tuple[str, int], int] = defaultdict(int)

    def poll(self, timeout_s: float) -> list[object]:
        raw = super().poll(timeout_s)
        for item in raw:
            if isinstance(item, dict) and "evaluation_cpu_s" in item:
                key = (str(item["experiment_id"]), int(item["generation"]))
                self.evaluation_cpu_s[key] += float(item["evaluation_cpu_s"])
                self.results[key] += 1
        return raw


class PrivateRedis:
    """``with PrivateRedis() as url:`` a redis-server on a free local port, no persistence,
    stopped on exit. `available()` says whether redis-server is installed."""

    def __init__(self) -> None:
        self.port = 0
        self._process: subprocess.Popen[bytes] | None = None
        self._dir: tempfile.TemporaryDirectory[str] | None = None

    @staticmethod
    def available() -> bool:
        return shutil.which("redis-server") is not None

    def __enter__(self) -> str:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self._dir = tempfile.TemporaryDirectory()
        self._process = subprocess.Popen(
            [
                "redis-server",
                "--port",
                str(self.port),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
                "--appendonly",
                "no",
                "--dir",
                self._dir.name,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        url = f"redis://127.0.0.1:{self.port}/0"
        deadline = time.monotonic() + 10
        while True:
            try:
                Redis.from_url(url, socket_timeout=1).ping()
                return url
            except Exception:
                if time.monotonic() > deadline or self._process.poll() is not None:
                    self.__exit__()
                    raise RuntimeError(f"redis-server did not start on port {self.port}") from None
                time.sleep(0.05)

    def __exit__(self, *exc: object) -> None:
        if self._process is not None:
            self._process.terminate()
            self._process.wait(timeout=10)
            self._process = None
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None


def start_workers(
    redis_url: str, queue: str, n: int, tree: Path | None = None
) -> list[subprocess.Popen[bytes]]:
    """``n`` `umevo worker` processes on ``queue`` (named ``{queue}-k``), each in a session
    of its own, their output discarded: run from the checkout ``tree`` (its directory and
    PYTHONPATH), else from this one with the environment's PYTHONPATH."""
    env = os.environ | {"UMEVO_REDIS_URL": redis_url, "UMEVO_QUEUE": queue}
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return [
        subprocess.Popen(
            [sys.executable, "-m", "server.cli.main", "worker", "--name", f"{queue}-{k}"],
            cwd=REPO if tree is None else tree,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for k in range(n)
    ]


def wait_for_workers(connection: Redis, queue: str, workers: int, timeout_s: float = 120.0) -> None:
    """Until ``workers`` workers have registered on ``queue`` (they warm their kernels before
    they do): a run started before would size its first batches for fewer workers."""
    deadline = time.monotonic() + timeout_s
    while len(live_workers(connection, queue=Queue(queue, connection=connection))) < workers:
        if time.monotonic() > deadline:
            raise RuntimeError(f"{workers} workers did not register within {timeout_s:.0f} s")
        time.sleep(0.2)


class StorageClock(SqlStorage):
    """`SqlStorage` that adds up, per public method, its calls and the CPU time (of the
    calling thread) they took: which of the coordinator's storage work costs what."""

    def __getattribute__(self, name: str) -> Any:
        attribute = super().__getattribute__(name)
        if name.startswith("_") or not callable(attribute):
            return attribute
        state = super().__getattribute__("__dict__")
        calls: dict[str, list[float]] = state.setdefault(
            "_cpu_clock_rows", defaultdict(lambda: [0, 0.0])
        )

        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.thread_time()
            try:
                return attribute(*args, **kwargs)
            finally:
                row = calls[name]
                row[0] += 1
                row[1] += time.thread_time() - started

        return timed

    def clock(self) -> dict[str, dict[str, float]]:
        """{method: {"calls": n, "cpu_s": s}}, costliest first."""
        rows = self.__dict__.get("_cpu_clock_rows", {})
        ordered = sorted(rows.items(), key=lambda kv: -kv[1][1])
        return {name: {"calls": row[0], "cpu_s": row[1]} for name, row in ordered}
