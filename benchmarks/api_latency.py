"""API latency while the embedded server computes: the dashboard's reads against a real
`umevo serve` (SQLite in a fresh data dir, its local process pool, no Redis) whose evaluation
keeps every pool process busy for the whole window.

    python benchmarks/api_latency.py [--clients 50] [--seconds 30] [--think-s 0] [--in-step]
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
case: latency is then about clients / throughput), or pauses `--think-s` seconds on average in
between (0.75: a dashboard's experiment page, two requests per 1.5 s poll), each pause drawn
from 0.5-1.5 x `--think-s` after a first one of 0-1 x (the clients' polls fall at different
moments, as independent dashboards' do); `--in-step` makes every pause exactly `--think-s`
from a common start, so all the clients ask at once, in bursts.

Printed: requests/s, p50/p90/p99/max per route and overall, the share of requests answered
within 250 ms as the clients saw it and by the server's own request histogram (its time from
a request's first byte in to its last out: the difference is time spent outside the app, in
the event loop's queue, the kernel or the clients), failures (any answer other than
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
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.api_latency_service import (  # noqa: E402
    TOKEN,
    answered_within,
    cpu_s,
    free_port,
    share_within,
    start_umevo,
    wait_for,
)

TARGET_S = 0.25  # issue 13's p99 bound, one of the request histogram's bucket bounds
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
    pacing: Pacing,
) -> None:
    rng = random.Random(seed)
    names = [name for name, _ in ROUTES]
    weights = [weight for _, weight in ROUTES]
    await asyncio.sleep(pacing.first_pause_s(rng))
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
        await asyncio.sleep(pacing.pause_s(rng))


@dataclass(frozen=True)
class Pacing:
    """Each client's pause after an answer: ``think_s`` on average, drawn uniformly from
    0.5-1.5 x ``think_s`` after a first pause of 0-1 x ``think_s`` (dashboards open at
    different moments and poll on timers of their own), or exactly ``think_s`` from a
    common start with ``in_step`` (every client polls at the same moment: bursts of
    ``--clients`` requests)."""

    think_s: float
    in_step: bool = False

    def first_pause_s(self, rng: random.Random) -> float:
        return 0.0 if self.in_step else self.think_s * rng.random()

    def pause_s(self, rng: random.Random) -> float:
        return self.think_s if self.in_step else self.think_s * rng.uniform(0.5, 1.5)


async def _load(
    base: str, experiment_id: str, clients: int, seconds: float, pacing: Pacing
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
                _client(http, experiment_id, k, until, latencies, failures, progress, pacing)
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


def measure(
    clients: int,
    seconds: float,
    think_s: float = 0.0,
    coordinator_process: bool = False,
    in_step: bool = False,
) -> dict[str, Any]:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    serve = ["serve", "--port", str(port), *(["--no-coordinator"] if coordinator_process else [])]
    with tempfile.TemporaryDirectory(prefix="umevo-api-latency-") as tmp:
        log = Path(tmp) / "serve.log"
        server = start_umevo(Path(tmp) / "data", serve, log)
        coordinator = (
            start_umevo(Path(tmp) / "data", ["coordinator"], Path(tmp) / "coordinator.log")
            if coordinator_process
            else None
        )
        # The process whose pool evaluates, and its log.
        evaluator, evaluator_log = (
            (server, log) if coordinator is None else (coordinator, Path(tmp) / "coordinator.log")
        )
        try:
            wait_for(
                "umevo serve to answer",
                lambda: httpx.get(f"{base}/health", timeout=2).status_code == 200,
                server,
                log,
                120,
            )
            created = httpx.post(
                f"{base}/experiments",
                json=SPEC,
                # A long run, on purpose: it only has to keep the server busy while timed.
                headers={"Authorization": f"Bearer {TOKEN}", "Confirm-Compute": "yes"},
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

            wait_for("generation 1 to complete", evaluating, evaluator, evaluator_log, 300)
            first = httpx.get(f"{base}/experiments/{experiment_id}", timeout=30).json()
            answered_before = answered_within(base, TARGET_S)
            cpu_before, wall_before = cpu_s(server, coordinator), time.perf_counter()
            client_before = time.process_time()
            pacing = Pacing(think_s, in_step)
            outcome = asyncio.run(_load(base, experiment_id, clients, seconds, pacing))
            wall = time.perf_counter() - wall_before
            cpu_after = cpu_s(server, coordinator)
            client_cpu = time.process_time() - client_before
            answered_after = answered_within(base, TARGET_S)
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
        "in_step": in_step,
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
        "within_250_ms": {
            "clients": round(float(np.mean(np.array(every) <= TARGET_S)), 4) if every else None,
            "server": share_within(answered_before, answered_after),
        },
        "routes": {name: _quantiles(values, seconds) for name, values in latencies.items()},
        "failures": len(outcome["failures"]),
        "failure_examples": outcome["failures"][:5],
    }


def _print(figures: dict[str, Any]) -> None:
    print(
        f"api latency: {figures['clients']} clients for {figures['seconds']:g} s "
        f"(think {figures['think_s']:g} s{', in step' if figures['in_step'] else ''}) against "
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
    within = figures["within_250_ms"]
    print(
        f"answered within 250 ms: {within['clients']} as the clients saw it, "
        f"{within['server']} by the server's own clock (GET /metrics)"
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
        "--in-step",
        action="store_true",
        help="every client pauses exactly --think-s, from a common start (bursts)",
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
    figures = measure(
        args.clients, args.seconds, args.think_s, args.coordinator_process, args.in_step
    )
    if args.json:
        print(json.dumps(figures))
    else:
        _print(figures)
    return 0 if figures["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
