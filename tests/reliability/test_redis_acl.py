"""The Redis ACL recipe (deploy/redis-acl.conf): a real `umevo worker` on the narrow worker
account and a coordinator on the full one run an experiment to the undisturbed result, while
the worker account is refused administration, keys outside RQ's and umevo's, and publishing
(RQ's commands to other workers, e.g. shutdown), and unauthenticated clients everything. It
still may push a result (what verification is for). Uses a private redis-server on a free port."""

from __future__ import annotations

import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from redis import Redis
from redis.exceptions import AuthenticationError, NoPermissionError, RedisError, ResponseError
from rq.command import send_shutdown_command

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.messages import RESULTS_KEY
from server.execution.rq_executor import RQExecutor
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.e2e.test_determinism import _start_worker, _stop_workers
from tests.reliability.conftest import FAULT_SPEC
from tests.services import tool_missing
from tests.serving import REPO

pytestmark = pytest.mark.redis

RECIPE = REPO / "deploy" / "redis-acl.conf"
PASSWORDS = {
    "CHANGE-ME-COORDINATOR-PASSWORD": "coordinator-test-password",
    "CHANGE-ME-WORKER-PASSWORD": "worker-test-password",
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def acl_redis(tmp_path: Path) -> Iterator[int]:
    """A redis-server started with the recipe (its passwords replaced); yields its port."""
    if shutil.which("redis-server") is None:
        tool_missing("redis-server", "redis-server", "the ACL recipe cannot be started")
    text = RECIPE.read_text()
    for placeholder, password in PASSWORDS.items():
        assert placeholder in text
        text = text.replace(placeholder, password)
    conf = tmp_path / "redis-acl.conf"
    conf.write_text(text)
    port = _free_port()
    proc = subprocess.Popen(
        [
            "redis-server",
            str(conf),
            "--port",
            str(port),
            "--bind",
            "127.0.0.1",
            "--save",
            "",
            "--appendonly",
            "no",
            "--dir",
            str(tmp_path),
        ],
        stdout=(tmp_path / "redis.log").open("wb"),
        stderr=subprocess.STDOUT,
    )
    admin = Redis(port=port, username="umevo", password=PASSWORDS["CHANGE-ME-COORDINATOR-PASSWORD"])
    deadline = time.monotonic() + 10
    while True:
        try:
            admin.ping()
            break
        except RedisError:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"redis-server did not start: {(tmp_path / 'redis.log').read_text()}")
            time.sleep(0.05)
    try:
        yield port
    finally:
        proc.kill()
        proc.wait()


def test_workers_on_the_acl_account_run_an_experiment_and_cannot_administer_redis(
    acl_redis: int, tmp_path: Path
) -> None:
    port = acl_redis
    coordinator_url = f"redis://umevo:coordinator-test-password@127.0.0.1:{port}/0"
    worker_url = f"redis://umevo-worker:worker-test-password@127.0.0.1:{port}/0"
    url = f"sqlite:///{tmp_path / 'acl.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(FAULT_SPEC, FAULT_SPEC["seed"], "acl")
    logs = [tmp_path / "worker.log"]
    workers = [_start_worker(worker_url, "umevo", "acl-worker", logs[0])]
    try:
        with RQExecutor(coordinator_url) as executor:
            config = CoordinatorConfig(batch_size=2, verify_results=True)
            final = Coordinator(storage, executor, config).run_until_done(experiment.id, 120)
            denied = executor.connection.execute_command("ACL", "LOG")
    finally:
        _stop_workers(workers, logs)
    assert final.status == ExperimentStatus.COMPLETED, logs[0].read_text()[-3000:]
    assert_same_run(stored_run(storage, experiment.id), reference_run(FAULT_SPEC))
    assert denied == [], "RQ needed a command or key the worker account lacks"

    worker = Redis.from_url(worker_url)
    for refused in (
        worker.flushdb,
        worker.flushall,
        lambda: worker.keys("*"),
        lambda: worker.config_get("*"),
        lambda: worker.set("other:app:key", "x"),
        lambda: worker.get("other:app:key"),
        lambda: worker.set("umevo:trajectory:" + "0" * 32, b"x"),  # read only: the coordinator's
        lambda: worker.eval("return 1", 0),
        lambda: worker.execute_command("ACL", "LIST"),
        lambda: worker.execute_command("CLIENT", "KILL", "ID", "1"),
        worker.shutdown,
        lambda: send_shutdown_command(worker, "acl-worker"),  # RQ's command: a PUBLISH
    ):
        with pytest.raises(NoPermissionError):
            refused()
    with pytest.raises((AuthenticationError, ResponseError)):
        Redis(port=port).ping()  # no account: refused
    # What an ACL cannot stop: the worker may answer a job, truthfully or not.
    assert worker.rpush(RESULTS_KEY, "{}") == 1
