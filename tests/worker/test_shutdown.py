"""A long-running (not burst) worker stops on SIGTERM, idle or not, with status 0; RQ's
shutdown command over Redis stops a real `umevo worker` too, but it says so in its log and
exits with a status of its own, so that `restart: on-failure` policies bring it back."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from rq import Queue
from rq.command import send_shutdown_command
from rq.serializers import JSONSerializer

from server.execution.messages import BatchResult
from server.execution.rq_executor import EVALUATE_FUNCTION
from tests.worker.support import REPO_ROOT, RedisSandbox, chromosomes, make_job, tiny_spec
from worker.worker import SHUTDOWN_COMMAND_EXIT_STATUS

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


@contextmanager
def umevo_worker(sandbox: RedisSandbox) -> Iterator[subprocess.Popen[str]]:
    """A real `umevo worker` on the sandbox's queue, killed on the way out if still running."""
    args = [sys.executable, "-m", "server.cli.main", "worker", "--name", sandbox.worker_name()]
    env = {k: v for k, v in os.environ.items() if not k.startswith("UMEVO_")}
    env |= {"PYTHONPATH": str(REPO_ROOT), "UMEVO_REDIS_URL": sandbox.url}
    env["UMEVO_QUEUE"] = sandbox.queue
    with subprocess.Popen(
        args,
        cwd=REPO_ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    ) as process:
        try:
            yield process
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)


def wait_for(
    sandbox: RedisSandbox, process: subprocess.Popen[str], state: str, timeout_s: float = 60
) -> None:
    """Until the worker is in ``state`` (idle, busy) and listens on its command channel."""
    name = sandbox.worker_name()
    redis, channel = sandbox.connection, f"rq:pubsub:{name}"
    deadline = time.monotonic() + timeout_s
    while (
        redis.hget(f"rq:worker:{name}", "state") != state.encode()
        or redis.pubsub_numsub(channel)[0][1] < 1
    ):
        assert process.poll() is None, f"the worker exited: {process.communicate()}"
        assert time.monotonic() < deadline, f"the worker was never {state}"
        time.sleep(0.01)


def finish(process: subprocess.Popen[str], what: str) -> tuple[str, str]:
    """Its stdout and stderr once it exits (within 60 s: else a failure showing its log)."""
    try:
        return process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        stdout, stderr = process.communicate()
        pytest.fail(f"the worker did not stop on {what}; its log:\n{stdout}\n{stderr}")


def assert_says_it_was_a_shutdown_command(name: str, log: str) -> None:
    assert (
        f"Worker {name}: received RQ's 'shutdown' command over Redis (a message published on "
        f"rq:pubsub:{name}, not a signal)"
    ) in log
    assert "a restart policy (docker compose restart: on-failure or unless-stopped" in log
    assert "the Redis accounts of deploy/redis-acl.conf" in log
    assert "exiting with status 75" in log
    assert "Traceback" not in log


def test_a_shutdown_command_over_redis_is_logged_and_exits_with_its_own_status(
    redis_sandbox: RedisSandbox,
) -> None:
    with umevo_worker(redis_sandbox) as process:
        wait_for(redis_sandbox, process, "idle")
        send_shutdown_command(redis_sandbox.connection, redis_sandbox.worker_name())
        stdout, stderr = finish(process, "the shutdown command")
    assert_says_it_was_a_shutdown_command(redis_sandbox.worker_name(), stdout + stderr)
    assert process.returncode == SHUTDOWN_COMMAND_EXIT_STATUS == 75, stdout + stderr


def test_a_busy_worker_told_to_shut_down_finishes_its_job_first(
    redis_sandbox: RedisSandbox,
) -> None:
    spec = tiny_spec(steps=20_000)
    job = make_job(spec, chromosomes(spec, 40), experiment_id=redis_sandbox.experiment_id)
    with umevo_worker(redis_sandbox) as process:
        wait_for(redis_sandbox, process, "idle")
        queue = Queue(
            redis_sandbox.queue, connection=redis_sandbox.connection, serializer=JSONSerializer
        )
        queue.enqueue_call(
            EVALUATE_FUNCTION,
            args=(job.model_dump(mode="json"),),
            kwargs={"results_key": redis_sandbox.results_key},
        )
        wait_for(redis_sandbox, process, "busy")
        send_shutdown_command(redis_sandbox.connection, redis_sandbox.worker_name())
        stdout, stderr = finish(process, "the shutdown command")
    assert_says_it_was_a_shutdown_command(redis_sandbox.worker_name(), stdout + stderr)
    assert process.returncode == 75, stdout + stderr
    results = redis_sandbox.connection.lrange(redis_sandbox.results_key, 0, -1)
    assert len(results) == 1, stdout + stderr
    batch = BatchResult.model_validate_json(results[0])
    assert batch.experiment_id == redis_sandbox.experiment_id
    assert batch.rows == 40


def test_umevo_worker_stopped_by_sigterm_exits_0_and_mentions_no_command(
    redis_sandbox: RedisSandbox,
) -> None:
    with umevo_worker(redis_sandbox) as process:
        wait_for(redis_sandbox, process, "idle")
        process.send_signal(signal.SIGTERM)
        stdout, stderr = finish(process, "SIGTERM")
    assert process.returncode == 0, stdout + stderr
    assert "shutdown' command" not in stdout + stderr
    assert "warm shut down requested" in stdout
