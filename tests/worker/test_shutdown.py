"""A long-running (not burst) worker stops on SIGTERM, idle or not."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from tests.worker.support import REPO_ROOT, RedisSandbox

pytestmark = pytest.mark.redis

CODE = (
    "import sys\n"
    "from worker.worker import run_worker\n"
    "run_worker(sys.argv[1], queues=(sys.argv[2],), name=sys.argv[3])\n"
)


def test_an_idle_worker_stops_on_sigterm(redis_sandbox: RedisSandbox) -> None:
    name = redis_sandbox.worker_name()
    args = [sys.executable, "-c", CODE, redis_sandbox.url, redis_sandbox.queue, name]
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    with subprocess.Popen(
        args, cwd=REPO_ROOT, env=env, stderr=subprocess.PIPE, text=True, start_new_session=True
    ) as process:
        try:
            deadline = time.monotonic() + 60
            key = f"rq:worker:{name}"
            while redis_sandbox.connection.hget(key, "state") != b"idle":
                assert process.poll() is None and time.monotonic() < deadline, "never idle"
                time.sleep(0.05)
            process.send_signal(signal.SIGTERM)
            _, stderr = process.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            _, stderr = process.communicate()
            pytest.fail(f"the idle worker ignored SIGTERM; its log:\n{stderr[-3000:]}")
    assert process.returncode == 0, stderr
    assert "reconnecting" not in stderr
