"""With no live worker on the server's Redis queue, what a person follows an experiment with
says so: `umevo status ID` and `umevo watch ID` (the dashboard's experiment page:
tests/dashboard/test_no_live_workers.py, on the same server fixture)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from redis import Redis
from redis.exceptions import RedisError

from tests.services import REDIS_URL, service_missing
from tests.serving import REPO, serving

TOKEN = "no-workers-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SPEC = {
    "name": "waits",
    "seed": 1,
    "evaluation": {"steps": 50, "copies": 1},
    "ga": {"population_size": 4, "generations": 3},
}


@pytest.fixture
def server_without_workers(tmp_path: Path) -> Iterator[tuple[str, str, str]]:
    """A real `umevo serve` dispatching to a queue of its own on the test Redis, no worker on
    it, and one submitted experiment: (url, experiment id, queue). Its jobs are removed from
    Redis afterwards."""
    try:
        redis = Redis.from_url(REDIS_URL, socket_timeout=2)
        redis.ping()
    except RedisError as exc:
        service_missing(f"Redis is not reachable at {REDIS_URL} ({exc}); start it")
    queue = f"umevo-test-{uuid.uuid4().hex[:10]}"
    env = {"UMEVO_REDIS_URL": REDIS_URL, "UMEVO_QUEUE": queue, "UMEVO_API_TOKEN": TOKEN}
    try:
        with serving(tmp_path / "data", tmp_path / "serve.log", env) as url:
            created = httpx.post(f"{url}/experiments", json=SPEC, headers=AUTH)
            assert created.status_code == 201, created.text
            experiment_id = created.json()["id"]
            yield url, experiment_id, queue
    finally:
        jobs = [j.decode() for j in redis.lrange(f"rq:queue:{queue}", 0, -1)]
        redis.delete(f"rq:queue:{queue}", *[f"rq:job:{job}" for job in jobs])
        redis.srem("rq:queues", f"rq:queue:{queue}")
        redis.close()


def umevo(*args: str, url: str) -> subprocess.Popen[str]:
    env = dict(os.environ) | {"PYTHONPATH": str(REPO), "UMEVO_SERVER": url, "COLUMNS": "200"}
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def test_status_and_watch_say_no_live_workers_while_the_experiment_waits(
    server_without_workers: tuple[str, str, str],
) -> None:
    url, experiment_id, queue = server_without_workers
    status = umevo("status", experiment_id, url=url)
    out, err = status.communicate(timeout=120)
    assert status.returncode == 0, err
    assert "no live workers: nothing evaluates this experiment until a worker serves" in out
    assert f"queue '{queue}'" in out and "umevo worker" in out

    watch = umevo("watch", experiment_id, "--interval", "0.2", url=url)
    assert watch.stdout is not None
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(watch.stdout or []), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while not any("no live workers" in line for line in lines):
        assert watch.poll() is None and time.monotonic() < deadline, "".join(lines)
        time.sleep(0.1)
    cancelled = httpx.post(f"{url}/experiments/{experiment_id}/cancel", headers=AUTH)
    assert cancelled.status_code == 200
    assert watch.wait(timeout=120) == 1
    reader.join(10)
    text = "".join(lines)
    assert (
        f"no live workers: nothing evaluates this experiment until a worker serves the "
        f"server's queue '{queue}'" in " ".join(text.split())
    )
    assert f"{experiment_id} cancelled" in text
