"""`benchmarks/api_latency.py` runs against a real `umevo serve` and reports what it promises
(no timing is judged)."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # three real servers, each started, loaded and stopped

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "api_latency.py"
ROUTES = {
    "/experiments/{id}",
    "/experiments/{id}/generations",
    "/experiments/{id}/generations?offset",
    "/experiments/{id}/best",
    "/experiments",
    "/health",
    "/workers",
    "/metrics",
}


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--clients", "3", "--seconds", "2", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_the_api_latency_benchmark_prints_the_figures_per_route_and_no_failures() -> None:
    done = _run()
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("api latency: 3 clients for 2 s (think 0 s) against umevo serve")
    assert "(SQLite, 2 pool processes" in lines[0] or "(SQLite, 1 pool processes" in lines[0]
    assert lines[1].startswith("cores busy: server ")
    header = ["route", "req/s", "p50", "ms", "p90", "ms", "p99", "ms", "max", "ms"]
    assert lines[2].split() == header
    overall = lines[3].split()
    assert overall[0] == "overall" and len(overall) == 6 and float(overall[1]) > 0
    assert {line.split()[0] for line in lines[4:-2]} == ROUTES
    assert lines[-2].startswith("answered within 250 ms: ")
    assert lines[-1] == "failures: 0"


def test_the_api_latency_benchmark_reports_json_with_the_pool_busy() -> None:
    done = _run("--json")
    assert done.returncode == 0, done.stdout + done.stderr
    figures = json.loads(done.stdout)
    assert figures["benchmark"] == "api_latency" and figures["failures"] == 0
    assert figures["pool_processes"] >= 1 and figures["cpu_cores_busy"]["pool"] > 0
    assert set(figures["routes"]) == ROUTES
    overall = figures["overall"]
    assert overall["requests"] > 0
    assert 0 < overall["p50_ms"] <= overall["p90_ms"] <= overall["p99_ms"] <= overall["max_ms"]
    # The server's own histogram counts the window's requests (and the benchmark's scrape).
    within = figures["within_250_ms"]
    assert 0 <= within["clients"] <= 1 and 0 <= within["server"] <= 1


def test_the_api_latency_benchmark_runs_the_coordinator_in_a_process_of_its_own() -> None:
    done = _run("--coordinator-process", "--json")
    assert done.returncode == 0, done.stdout + done.stderr
    figures = json.loads(done.stdout)
    assert figures["coordinator_process"] is True and figures["failures"] == 0
    cores = figures["cpu_cores_busy"]
    assert set(cores) == {"server", "coordinator", "pool", "clients"}
    assert cores["coordinator"] > 0 and cores["pool"] > 0  # it evaluates, not the API process
    assert figures["generations_during_window"] >= 0
    assert set(figures["routes"]) == ROUTES


def test_clients_pause_out_of_step_on_average_think_s_unless_asked_to_poll_in_step() -> None:
    sys.path.insert(0, str(SCRIPT.parents[1]))
    from benchmarks.api_latency import Pacing

    rng = random.Random(5)
    apart, together = Pacing(0.75), Pacing(0.75, in_step=True)
    firsts = [apart.first_pause_s(rng) for _ in range(2000)]
    pauses = [apart.pause_s(rng) for _ in range(2000)]
    assert min(firsts) >= 0 and max(firsts) < 0.75 and len(set(firsts)) == len(firsts)
    assert min(pauses) >= 0.375 and max(pauses) <= 1.125
    assert abs(sum(pauses) / len(pauses) - 0.75) < 0.02  # the same mean rate as in step
    assert {together.first_pause_s(rng) for _ in range(10)} == {0.0}
    assert {together.pause_s(rng) for _ in range(10)} == {0.75}
