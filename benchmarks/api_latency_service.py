"""The umevo processes `api_latency.py` measures: starting `umevo serve` (and, apart from it,
`umevo coordinator`) on a fresh data directory, waiting for them, the CPU they use, and the
server's own count of the requests it answered within a bound (its request histogram)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
from prometheus_client.parser import text_string_to_metric_families

REPO = Path(__file__).resolve().parents[1]
TOKEN = "api-latency-token"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_umevo(data_dir: Path, command: list[str], log_path: Path) -> subprocess.Popen[bytes]:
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


def wait_for(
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


def answered_within(base: str, limit_s: float) -> tuple[float, float]:
    """(GET requests the server answered within ``limit_s``, all it answered), from its own
    request-duration histogram on /metrics (the time inside the app, from its first byte in
    to its last out; `limit_s` must be one of the histogram's bounds)."""
    text = httpx.get(
        f"{base}/metrics", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30
    ).text
    within = total = 0.0
    for family in text_string_to_metric_families(text):
        if family.name != "umevo_http_request_duration_seconds":
            continue
        for sample in family.samples:
            if sample.name.endswith("_bucket") and sample.labels.get("method") == "GET":
                if sample.labels["le"] == "+Inf":
                    total += sample.value
                elif float(sample.labels["le"]) == limit_s:
                    within += sample.value
    return within, total


def share_within(before: tuple[float, float], after: tuple[float, float]) -> float | None:
    """The share of the requests answered between two histogram reads that took at most
    the bound: what the server itself spent on them, without the clients' side."""
    answered = after[1] - before[1]
    return round((after[0] - before[0]) / answered, 4) if answered else None


def cpu_s(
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
