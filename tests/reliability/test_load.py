"""Load: 50 concurrent clients of mixed reads and writes against a real `umevo serve` while an
experiment runs, on SQLite and on Postgres. No request may fail, latencies are reported, and
the running experiment still ends exactly as an undisturbed run.

The clients share one httpx connection pool (httpx's default limits: 100 connections, 20 kept
alive, a 5 s keep-alive expiry), as the threads of a real client program do. Beside them, a
monitoring program's threads read the experiment every 5 s over a pool of their own that keeps
idle connections 15 s: their connections idle for 5 s between reads, just where a server that
closes idle connections after 5 s (uvicorn's default) races the client reusing them
(docs/RELIABILITY.md row 11).
Failures are counted by kind (the exception type, or the HTTP status) and printed.

`UMEVO_LOAD_SECONDS` sets the duration (default 30); run with `-s` to see the figures.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import httpx
import numpy as np
import pytest

from server.storage import SqlStorage, migrate
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.reliability.test_processes import LONGER_SPEC
from tests.serving import free_port, start_serve, wait_until_serving
from tests.serving import stop as stop_serving

CLIENTS = 50
POLLERS = 5  # the monitoring program's threads
POLL_S = 5.0  # between their reads: uvicorn's default keep-alive timeout
POLLER_EXPIRY_S = 15.0
SECONDS = float(os.environ.get("UMEVO_LOAD_SECONDS", "30"))
TOKEN = "load-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
# Each client's own experiment is cancelled at once; its budget only has to outlast that.
TINY = {
    "name": "load-tiny",
    "ga": {"population_size": 2, "generations": 10_000},
    "evaluation": {"steps": 10, "copies": 1},
}


def _serve(tmp: Path, port: int, database_url: str | None) -> subprocess.Popen[bytes]:
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "1", "UMEVO_BATCH_SIZE": "2"}
    if database_url is not None:
        env["UMEVO_DATABASE_URL"] = database_url
    return start_serve(tmp / "data", port, tmp / "serve.log", env)


Failure = tuple[str, str]  # (kind: exception type or "HTTP <status>", what happened)


def _client(
    http: httpx.Client,
    experiment_id: str,
    seed: int,
    stop: threading.Event,
    latencies: list[float],
    failures: list[Failure],
) -> None:
    """Reads of the running experiment and of the lists; writes that make no new work: a
    retried POST with the client's idempotency key, and re-cancelling its own experiment.
    ``http`` is the pool every client thread shares."""
    rng = random.Random(seed)
    key = {"Idempotency-Key": f"load-client-{seed}"}
    try:
        own = http.post("/experiments", json=TINY | {"seed": seed}, headers=AUTH | key)
        if own.status_code != 201:
            failures.append(
                (f"HTTP {own.status_code}", f"creating its experiment: {own.text[:200]}")
            )
            return
        own_id = own.json()["id"]
        cancelled = http.post(f"/experiments/{own_id}/cancel", headers=AUTH)
        if cancelled.status_code != 200:
            failures.append(
                (
                    f"HTTP {cancelled.status_code}",
                    f"cancelling its experiment: {cancelled.text[:300]}",
                )
            )
            return
    except httpx.HTTPError as exc:
        failures.append((type(exc).__name__, f"creating or cancelling its experiment: {exc!r}"))
        return
    while not stop.is_set():
        roll = rng.random()
        started = time.perf_counter()
        expected: tuple[int, ...] = (200, 201)
        try:
            if roll < 0.30:
                response = http.get(f"/experiments/{experiment_id}")
            elif roll < 0.50:
                response = http.get("/experiments", params={"limit": 20})
            elif roll < 0.65:
                response = http.get(f"/experiments/{experiment_id}/generations")
            elif roll < 0.72:
                response = http.get("/health")
            elif roll < 0.77:
                response = http.get("/metrics")
            elif roll < 0.87:
                response = http.post("/experiments", json=TINY | {"seed": seed}, headers=AUTH | key)
            elif roll < 0.95:
                response = http.post(f"/experiments/{own_id}/cancel", headers=AUTH)
            else:
                response = http.post("/experiments", json=TINY | {"seed": -1}, headers=AUTH)
                expected = (422,)  # a refusal, asked for
            if response.status_code not in expected:
                failures.append(
                    (
                        f"HTTP {response.status_code}",
                        f"{response.request.method} {response.request.url}: {response.text[:200]}",
                    )
                )
        except httpx.HTTPError as exc:
            request = exc.request if isinstance(exc, httpx.RequestError) else None
            where = f"{request.method} {request.url}" if request is not None else "?"
            failures.append((type(exc).__name__, f"{where}: {exc!r}"))
            continue
        latencies.append(time.perf_counter() - started)


def _poller(
    http: httpx.Client,
    experiment_id: str,
    stop: threading.Event,
    latencies: list[float],
    failures: list[Failure],
) -> None:
    """A monitoring loop: read the running experiment, wait POLL_S, again."""
    while not stop.wait(POLL_S):
        started = time.perf_counter()
        try:
            response = http.get(f"/experiments/{experiment_id}")
        except httpx.HTTPError as exc:
            failures.append((type(exc).__name__, f"poll GET /experiments/{experiment_id}: {exc!r}"))
            continue
        if response.status_code != 200:
            failures.append((f"HTTP {response.status_code}", f"poll: {response.text[:200]}"))
            continue
        latencies.append(time.perf_counter() - started)


@pytest.mark.slow  # SECONDS of load, then the run to its end
@pytest.mark.parametrize("backend", ["sqlite", "postgres"])
def test_fifty_clients_get_no_errors_and_the_run_is_undisturbed(backend, tmp_path, request, capsys):
    database_url = None
    if backend == "postgres":
        database_url = request.getfixturevalue("empty_database_url_postgres")
        migrate.upgrade(database_url)
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    server = _serve(tmp_path, port, database_url)
    stop = threading.Event()
    latencies: list[float] = []
    failures: list[Failure] = []
    # One pool for every client thread, httpx's default limits and keep-alive expiry.
    shared = httpx.Client(base_url=base, timeout=30)
    # The pollers' pool keeps idle connections 15 s (aiohttp's default; Go's is 90 s, urllib3
    # sets no limit): past httpx's 5 s, so each poll reuses the connection of the last one.
    monitoring = httpx.Client(
        base_url=base, timeout=30, limits=httpx.Limits(keepalive_expiry=POLLER_EXPIRY_S)
    )
    try:
        wait_until_serving(base, server, tmp_path / "serve.log")
        created = httpx.post(f"{base}/experiments", json=LONGER_SPEC, headers=AUTH, timeout=10)
        assert created.status_code == 201, created.text
        experiment_id = created.json()["id"]
        threads = [
            threading.Thread(
                target=_client, args=(shared, experiment_id, k, stop, latencies, failures)
            )
            for k in range(CLIENTS)
        ]
        threads += [
            threading.Thread(
                target=_poller, args=(monitoring, experiment_id, stop, latencies, failures)
            )
            for _ in range(POLLERS)
        ]
        for thread in threads:
            thread.start()
        time.sleep(SECONDS)
        stop.set()
        for thread in threads:
            thread.join(60)
        deadline = time.monotonic() + 180
        while (
            httpx.get(f"{base}/experiments/{experiment_id}", timeout=10).json()["status"]
            != "completed"
        ):
            assert time.monotonic() < deadline, "the experiment did not finish"
            time.sleep(0.2)
    finally:
        stop.set()
        shared.close()
        monitoring.close()
        stop_serving(server)
    assert len(latencies) > CLIENTS
    ms = np.array(latencies) * 1000
    by_kind = Counter(kind for kind, _ in failures)
    figures = {
        "backend": backend,
        "clients": CLIENTS,
        "pollers": POLLERS,
        "seconds": SECONDS,
        "requests": len(ms) + len(failures),
        "requests_per_s": len(ms) / SECONDS,
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "failures": len(failures),
        "failures_by_kind": dict(by_kind),
    }
    with capsys.disabled():
        print(f"\nload: {json.dumps(figures)}")
        for kind, what in failures[:20]:
            print(f"  failed: {kind}: {what}")
    assert not failures, f"{len(failures)} failed requests {dict(by_kind)}, e.g. {failures[:3]}"
    url = database_url or f"sqlite:///{tmp_path / 'data' / 'umevo.sqlite'}"
    assert_same_run(stored_run(SqlStorage.from_url(url), experiment_id), reference_run(LONGER_SPEC))
