"""API latency while the embedded server computes: the dashboard's reads against a real
`umevo serve` (SQLite in a fresh data dir, its local process pool, no Redis) whose evaluation
keeps every pool process busy for the whole window.

    python benchmarks/api_latency.py [--clients 50] [--seconds 30] [--think-s 0]
        [--coordinator-process] [--json]

It starts `umevo serve` on a free port, submits a spec of 1000 x 5 x 2000 (ten times the
paper's population, so evaluation dominates each generation) with 20 000 generations, waits
until generation 1 has completed (evaluation is running on every pool process), then
`--clients` concurrent clients share one keep-alive connection pool (httpx.AsyncClient, as a
dashboard's browser or a script would) and poll for `--seconds`:

    GET /experiments/{id}                      25 %
    GET /experiments/{id}/generations          10 % (the whole history, a page being opened)
    GET /experiments/{id}/generations?offset=  15 % (the last few: the dashboard's poll)
    GET /experiments/{id}/best                 15 %
    GET /experiments?limit=20                  15 %
    GET /health                                10 %
    GET /workers                                5 %
    GET /metrics                                5 %

Each client sends its next request as soon as the last is answered (`--think-s 0`, the worst
case: latency is then about clients / throughput), or waits `--think-s` seconds in between
(0.75: a dashboard's experiment page, two requests per 1.5 s poll).

Printed: requests/s, p50/p90/p99/max per route and overall, failures (any answer other than
200, or a transport error), the generations the run completed during the window, and the
CPU the server process, its pool processes and the clients used (cores busy, from /proc and
this process's CPU time). The clients run
in this process, on the same machine: their own scheduling delay is part of each latency, as
it is for any client on a loaded machine. `UMEVO_*` variables in the environment reach the
server (e.g. `UMEVO_EVALUATION_NICE=0` to measure without the pool's lowered priority).

`--coordinator-process`: the same work split over two processes on the same data directory,
`umevo serve --no-coordinator` (the API) and `umevo coordinator` (the coordinator and its
process pool), so that the coordinator's work does not hold the API process's GIL; the cores
are then reported for the API process, the coordinator process and its pool.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
TOKEN = "api-latency-token"
SPEC: dict[str, Any] = {
    "name": "api-latency",
    "seed": 1,
    "organiser": {"behaviours": ["B1.1", "B2.1", "B3.1", "B4.1"], "degree": 2},
    "evaluation": {"copies": 5, "steps": 2000},
    "ga": {"population_size": 1000, "generations": 20_000},
}
ROUTES: tuple[tuple[str, float], ...] = (
    ("/experiments/{id}", 0.25),
    ("/experiments/{id}/generations", 0.10),
    ("/experiments/{id}/generations?offset", 0.15),
    ("/experiments/{id}/best", 0.15),
    ("/experiments", 0.15),
    ("/health", 0.10),
    ("/workers", 0.05),
    ("/metrics", 0.05),
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(data_dir: Path, command: list[str], log_path: Path) -> subprocess.Popen[bytes]:
    """`umevo <command>` in its own session (so killpg reaches its process pool)."""
    env = {
        k: v for k, v in os.environ.items() if k not in ("UMEVO_DATABASE_URL", "UMEVO_REDIS_URL")
    }
    env |= {"UMEVO_DATA_DIR": str(data_dir), "UMEVO_API_TOKEN": TOKEN}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", *command],
        cwd=REPO,
        env=env,
        stdout=log_path.open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def _wait_for(
    what: str, check: Any, server: subprocess.Popen[bytes], log: Path, timeout_s: float
) -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            found = check()
            if found:
                return found
        except httpx.HTTPError:
            pass
        if server.poll() is not None:
            raise SystemExit(f"umevo {server.args[3]} exited early:\n{log.read_text()[-3000:]}")
        if time.monotonic() > deadline:
            raise SystemExit(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.1)


def _group_cpu_s(pgid: int) -> dict[str, float]:
    """CPU seconds (user + system) of the server process and of the rest of its group."""
    tick = os.sysconf("SC_CLK_TCK")
    server = pool = 0.0
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) != pgid:  # fields[2] is the process group (field 5 of stat)
            continue
        cpu = (int(fields[11]) + int(fields[12])) / tick
        if int(entry.name) == pgid:
            server += cpu
        else:
            pool += cpu
    return {"server": server, "pool": pool}


def _url(route: str, experiment_id: str, generations: int) -> str:
    if route == "/experiments":
        return "/experiments?limit=20"
    if route.endswith("?offset"):
        return f"/experiments/{experiment_id}/generations?offset={max(0, generations - 2)}"
    return route.replace("{id}", experiment_id)


async def _client(
    http: httpx.AsyncClient,
    experiment_id: str,
    seed: int,
    until: float,
    latencies: dict[str, list[float]],
    failures: list[str],
    progress: list[int],
    think_s: float,
) -> None:
    rng = random.Random(seed)
    names = [name for name, _ in ROUTES]
    weights = [weight for _, weight in ROUTES]
    while time.perf_counter() < until:
        route = rng.choices(names, weights)[0]
        started = time.perf_counter()
        try:
            response = await http.get(_url(route, experiment_id, progress[0]))
        except httpx.HTTPError as exc:
            failures.append(f"GET {route}: {type(exc).__name__}: {exc}")
            continue
        elapsed = time.perf_counter() - started
        if response.status_code != 200:
            failures.append(f"GET {route}: {response.status_code} {response.text[:200]}")
            continue
        latencies[route].append(elapsed)
        if route == "/experiments/{id}":
            progress[0] = int(response.json().get("current_generation") or 0)
        if think_s > 0:
            await asyncio.sleep(think_s)


async def _load(
    base: str, experiment_id: str, clients: int, seconds: float, think_s: float
) -> dict[str, Any]:
    latencies: dict[str, list[float]] = {name: [] for name, _ in ROUTES}
    failures: list[str] = []
    progress = [0]
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    headers = {"Authorization": f"Bearer {TOKEN}"}
    async with httpx.AsyncClient(base_url=base, limits=limits, headers=headers, timeout=60) as http:
        until = time.perf_counter() + seconds
        await asyncio.gather(
            *(
                _client(http, experiment_id, k, until, latencies, failures, progress, think_s)
                for k in range(clients)
            )
        )
    return {"latencies": latencies, "failures": failures}


def _quantiles(values: list[float], seconds: float) -> dict[str, float | int]:
    if not values:
        return {"requests": 0}
    ms = np.array(values) * 1000
    return {
        "requests": len(values),
        "requests_per_s": round(len(values) / seconds, 1),
        "p50_ms": round(float(np.percentile(ms, 50)), 1),
        "p90_ms": round(float(np.percentile(ms, 90)), 1),
        "p99_ms": round(float(np.percentile(ms, 99)), 1),
        "max_ms": round(float(ms.max()), 1),
    }


def _cpu_s(
    server: subprocess.Popen[bytes], coordinator: subprocess.Popen[bytes] | None
) -> dict[str, float]:
    """CPU seconds of the server (and its pool), or, with a coordinator process, of the API
    process, the coordinator process and its pool."""
    api = _group_cpu_s(server.pid)
    if coordinator is None:
        return api
    evaluation = _group_cpu_s(coordinator.pid)
    return {
        "server": api["server"],
        "coordinator": evaluation["server"],
        "pool": evaluation["pool"],
    }


def measure(
    clients: int, seconds: float, think_s: float = 0.0, coordinator_process: bool = False
) -> dict[str, Any]:
    port = _free_port()
    base = f"http://127.0.0.1:{port}"
    serve = ["serve", "--port", str(port), *(["--no-coordinator"] if coordinator_process else [])]
    with tempfile.TemporaryDirectory(prefix="umevo-api-latency-") as tmp:
        log = Path(tmp) / "serve.log"
        server = _start(Path(tmp) / "data", serve, log)
        coordinator = (
            _start(Path(tmp) / "data", ["coordinator"], Path(tmp) / "coordinator.log")
            if coordinator_process
            else None
        )
        # The process whose pool evaluates, and its log.
        evaluator, evaluator_log = (
            (server, log) if coordinator is None else (coordinator, Path(tmp) / "coordinator.log")
        )
        try:
            _wait_for(
                "umevo serve to answer",
                lambda: httpx.get(f"{base}/health", timeout=2).status_code == 200,
                server,
                log,
                120,
            )
            created = httpx.post(
                f"{base}/experiments",
                json=SPEC,
                headers={"Authorization": f"Bearer {TOKEN}"},
                timeout=30,
            )
            if created.status_code != 201:
                raise SystemExit(f"submitting the spec: {created.status_code} {created.text}")
            experiment_id = created.json()["id"]

            def evaluating() -> bool:
                detail = httpx.get(f"{base}/experiments/{experiment_id}", timeout=5).json()
                return (
                    detail["status"] == "running" and (detail.get("current_generation") or 0) >= 1
                )

            _wait_for("generation 1 to complete", evaluating, evaluator, evaluator_log, 300)
            first = httpx.get(f"{base}/experiments/{experiment_id}", timeout=30).json()
            cpu_before, wall_before = _cpu_s(server, coordinator), time.perf_counter()
            client_before = time.process_time()
            outcome = asyncio.run(_load(base, experiment_id, clients, seconds, think_s))
            wall = time.perf_counter() - wall_before
            cpu_after = _cpu_s(server, coordinator)
            client_cpu = time.process_time() - client_before
            last = httpx.get(f"{base}/experiments/{experiment_id}", timeout=30).json()
            workers = httpx.get(
                f"{base}/workers", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30
            ).json()
        finally:
            for process in (server, coordinator):
                if process is not None and process.poll() is None:
                    os.killpg(process.pid, signal.SIGTERM)
                    process.wait(timeout=60)
    latencies: dict[str, list[float]] = outcome["latencies"]
    every = [value for values in latencies.values() for value in values]
    return {
        "benchmark": "api_latency",
        "clients": clients,
        "seconds": seconds,
        "think_s": think_s,
        "coordinator_process": coordinator_process,
        "pool_processes": workers.get("processes") if coordinator is None else "its own",
        "evaluation_nice": os.environ.get("UMEVO_EVALUATION_NICE", "default"),
        "generations_during_window": int(last.get("current_generation") or 0)
        - int(first.get("current_generation") or 0),
        "cpu_cores_busy": {
            **{name: round((cpu_after[name] - cpu_before[name]) / wall, 2) for name in cpu_after},
            "clients": round(client_cpu / wall, 2),
        },
        "overall": _quantiles(every, seconds),
        "routes": {name: _quantiles(values, seconds) for name, values in latencies.items()},
        "failures": len(outcome["failures"]),
        "failure_examples": outcome["failures"][:5],
    }


def _print(figures: dict[str, Any]) -> None:
    print(
        f"api latency: {figures['clients']} clients for {figures['seconds']:g} s "
        f"(think {figures['think_s']:g} s) against "
        + (
            "umevo serve --no-coordinator and umevo coordinator (SQLite, its pool, "
            if figures["coordinator_process"]
            else f"umevo serve (SQLite, {figures['pool_processes']} pool processes, "
        )
        + f"UMEVO_EVALUATION_NICE={figures['evaluation_nice']}); "
        f"{figures['generations_during_window']} generations completed meanwhile"
    )
    cores = figures["cpu_cores_busy"]
    print("cores busy: " + ", ".join(f"{name} {value:.2f}" for name, value in cores.items()))
    print(f"{'route':42} {'req/s':>7} {'p50 ms':>8} {'p90 ms':>8} {'p99 ms':>8} {'max ms':>8}")
    rows = [("overall", figures["overall"]), *figures["routes"].items()]
    for name, row in rows:
        if not row["requests"]:
            print(f"{name:42} {'-':>7}")
            continue
        print(
            f"{name:42} {row['requests_per_s']:7.1f} {row['p50_ms']:8.1f} {row['p90_ms']:8.1f} "
            f"{row['p99_ms']:8.1f} {row['max_ms']:8.1f}"
        )
    print(f"failures: {figures['failures']}")
    for example in figures["failure_examples"]:
        print(f"  {example}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument(
        "--think-s", type=float, default=0.0, help="each client's pause between requests"
    )
    parser.add_argument(
        "--coordinator-process",
        action="store_true",
        help="run the coordinator (and its pool) as `umevo coordinator`, apart from the API",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    if args.clients < 1 or args.seconds <= 0 or args.think_s < 0:
        parser.error("--clients must be at least 1, --seconds above 0 and --think-s at least 0")
    figures = measure(args.clients, args.seconds, args.think_s, args.coordinator_process)
    if args.json:
        print(json.dumps(figures))
    else:
        _print(figures)
    return 0 if figures["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
