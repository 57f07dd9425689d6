"""The Redis ACL recipe (deploy/redis-acl.conf), against a private redis-server started with it
on a free port: a real `umevo worker` on the narrow worker account and a coordinator on the
full one run an experiment to the undisturbed result, and the worker's refusals of planted
and failing jobs go through too, with nothing the worker sent denied (ACL LOG empty). Command
by command, the worker account is refused scripts and functions, key enumeration, other
databases, CLIENT TRACKING and the CLIENT subcommands RQ does not use, commands that allocate
more than they are sent, administration, keys outside RQ's and umevo's, and publishing (RQ's
commands to other workers, e.g. shutdown); unauthenticated clients everything. The server
holds a `maxmemory` whose `noeviction` policy refuses a write when full rather than evict a
queued job. It still may push a result (what verification is for)."""

from __future__ import annotations

import shutil
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from redis import Redis
from redis.exceptions import (
    AuthenticationError,
    NoPermissionError,
    RedisError,
    ResponseError,
)
from rq import Queue
from rq.command import send_shutdown_command
from rq.job import Job, JobStatus
from rq.serializers import JSONSerializer

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.messages import RESULTS_KEY
from server.execution.rq_executor import EVALUATE_FUNCTION, RQExecutor
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.e2e.test_determinism import _start_worker, _stop_workers
from tests.reliability.conftest import FAULT_SPEC
from tests.services import tool_missing
from tests.serving import REPO
from tests.worker.support import make_job, tiny_spec

pytestmark = pytest.mark.redis

RECIPE = REPO / "deploy" / "redis-acl.conf"
PASSWORDS = {
    "CHANGE-ME-COORDINATOR-PASSWORD": "coordinator-test-password",
    "CHANGE-ME-WORKER-PASSWORD": "worker-test-password",
}
COORDINATOR = ("umevo", PASSWORDS["CHANGE-ME-COORDINATOR-PASSWORD"])
WORKER = ("umevo-worker", PASSWORDS["CHANGE-ME-WORKER-PASSWORD"])
TRAJECTORY = "umevo:trajectory:" + "0" * 32
QUEUED = "rq:queue:umevo"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def _recipe_redis(folder: Path) -> Iterator[int]:
    """A redis-server started with the recipe (its passwords replaced); yields its port."""
    if shutil.which("redis-server") is None:
        tool_missing("redis-server", "redis-server", "the ACL recipe cannot be started")
    text = RECIPE.read_text()
    for placeholder, password in PASSWORDS.items():
        assert placeholder in text
        text = text.replace(placeholder, password)
    conf = folder / "redis-acl.conf"
    conf.write_text(text)
    port = _free_port()
    log = folder / "redis.log"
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
            str(folder),
        ],
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )
    admin = Redis(port=port, username=COORDINATOR[0], password=COORDINATOR[1])
    deadline = time.monotonic() + 10
    while True:
        try:
            admin.ping()
            break
        except RedisError:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"redis-server did not start: {log.read_text()}")
            time.sleep(0.05)
    try:
        yield port
    finally:
        proc.kill()
        proc.wait()


@pytest.fixture
def acl_redis(tmp_path: Path) -> Iterator[int]:
    with _recipe_redis(tmp_path) as port:
        yield port


@pytest.fixture(scope="module")
def shared_acl_redis(tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    """One recipe server for the command-by-command refusals (they change nothing)."""
    with _recipe_redis(tmp_path_factory.mktemp("acl")) as port:
        yield port


def _url(account: tuple[str, str], port: int) -> str:
    return f"redis://{account[0]}:{account[1]}@127.0.0.1:{port}/0"


def _wait_for(condition: Callable[[], bool], what: str, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_workers_on_the_acl_account_run_an_experiment_and_refuse_bad_jobs_with_nothing_denied(
    acl_redis: int, tmp_path: Path
) -> None:
    port = acl_redis
    url = f"sqlite:///{tmp_path / 'acl.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(FAULT_SPEC, FAULT_SPEC["seed"], "acl")
    logs = [tmp_path / "worker.log"]
    workers = [_start_worker(_url(WORKER, port), "umevo", "acl-worker", logs[0])]
    try:
        with RQExecutor(_url(COORDINATOR, port)) as executor:
            config = CoordinatorConfig(batch_size=2, verify_results=True)
            final = Coordinator(storage, executor, config).run_until_done(experiment.id, 120)
            # RQ's failure paths, under the worker account too: a job naming a function
            # outside the worker's allowlist, and an evaluation job that raises.
            admin = executor.connection
            queue = Queue("umevo", connection=admin, serializer=JSONSerializer)
            forbidden = queue.enqueue_call("os.getpid", job_id="acl-forbidden")
            spec = tiny_spec()
            broken = make_job(spec, np.zeros((1, 3)), experiment_id=experiment.id, batch=9)
            failing = queue.enqueue_call(
                EVALUATE_FUNCTION, args=(broken.model_dump(mode="json"),), job_id="acl-failing"
            )
            for job in (forbidden, failing):
                _wait_for(
                    lambda job=job: (
                        Job.fetch(job.id, admin, JSONSerializer).get_status() == JobStatus.FAILED
                    ),
                    f"the worker to refuse {job.id}",
                )
            denied = admin.execute_command("ACL", "LOG")
    finally:
        _stop_workers(workers, logs)
    assert final.status == ExperimentStatus.COMPLETED, logs[0].read_text()[-3000:]
    assert_same_run(stored_run(storage, experiment.id), reference_run(FAULT_SPEC))
    assert denied == [], "RQ needed a command or key the worker account lacks"
    assert "os.getpid" in logs[0].read_text()  # the refusal went through


# Each command the worker account must be refused, as the worker would send it.
REFUSED: dict[str, tuple[Any, ...]] = {
    # scripts and functions
    "EVAL": ("EVAL", "return 1", 0),
    "EVAL_RO": ("EVAL_RO", "return 1", 0),
    "EVALSHA": ("EVALSHA", "e0e1f9fabfc9d4800c877a703b823ac0578ff8db", 0),
    "EVALSHA_RO": ("EVALSHA_RO", "e0e1f9fabfc9d4800c877a703b823ac0578ff8db", 0),
    "FCALL": ("FCALL", "f", 0),
    "FCALL_RO": ("FCALL_RO", "f", 0),
    "FUNCTION LOAD": (
        "FUNCTION",
        "LOAD",
        "#!lua name=evil\nredis.register_function('f', function() return 1 end)",
    ),
    "FUNCTION DELETE": ("FUNCTION", "DELETE", "evil"),
    "FUNCTION FLUSH": ("FUNCTION", "FLUSH"),
    "FUNCTION LIST": ("FUNCTION", "LIST"),
    "FUNCTION DUMP": ("FUNCTION", "DUMP"),
    "FUNCTION RESTORE": ("FUNCTION", "RESTORE", b"\x00"),
    "FUNCTION KILL": ("FUNCTION", "KILL"),
    "SCRIPT LOAD": ("SCRIPT", "LOAD", "return 1"),
    "SCRIPT EXISTS": ("SCRIPT", "EXISTS", "e0e1f9fabfc9d4800c877a703b823ac0578ff8db"),
    "SCRIPT FLUSH": ("SCRIPT", "FLUSH"),
    "SCRIPT KILL": ("SCRIPT", "KILL"),
    # every key name
    "SCAN": ("SCAN", 0),
    "KEYS": ("KEYS", "*"),
    "RANDOMKEY": ("RANDOMKEY",),
    "DBSIZE": ("DBSIZE",),
    # other databases
    "SELECT 0": ("SELECT", 0),
    "SELECT 1": ("SELECT", 1),
    "MOVE": ("MOVE", "rq:x", 1),
    "SWAPDB": ("SWAPDB", 0, 1),
    # CLIENT subcommands RQ does not use
    "CLIENT TRACKING": ("CLIENT", "TRACKING", "ON", "BCAST", "PREFIX", "umevo:"),
    "CLIENT KILL": ("CLIENT", "KILL", "ID", "1"),
    "CLIENT LIST": ("CLIENT", "LIST"),
    "CLIENT PAUSE": ("CLIENT", "PAUSE", 10),
    "CLIENT NO-EVICT": ("CLIENT", "NO-EVICT", "ON"),
    "CLIENT CACHING": ("CLIENT", "CACHING", "YES"),
    "CLIENT GETREDIR": ("CLIENT", "GETREDIR"),
    "CLIENT UNBLOCK": ("CLIENT", "UNBLOCK", 1),
    "CLIENT REPLY": ("CLIENT", "REPLY", "ON"),
    # allocating more than is sent
    "SETRANGE": ("SETRANGE", "rq:big", 200_000_000, "x"),
    "SETBIT": ("SETBIT", "rq:big", 4_000_000_000, 1),
    "BITFIELD": ("BITFIELD", "rq:big", "SET", "u8", 1_600_000_000, 1),
    "APPEND": ("APPEND", "rq:big", "x"),
    "LSET": ("LSET", "rq:list", 0, "x"),
    "LINSERT": ("LINSERT", "rq:list", "BEFORE", "a", "b"),
    "SORT": ("SORT", "rq:list", "STORE", "rq:sorted"),
    "SUNIONSTORE": ("SUNIONSTORE", "rq:copy", "rq:set"),
    "ZUNIONSTORE": ("ZUNIONSTORE", "rq:copy", 1, "rq:zset"),
    "COPY": ("COPY", "rq:a", "rq:b"),
    "RESTORE": ("RESTORE", "rq:r", 0, b"\x00"),
    # administration
    "FLUSHDB": ("FLUSHDB",),
    "FLUSHALL": ("FLUSHALL",),
    "CONFIG GET": ("CONFIG", "GET", "*"),
    "CONFIG SET": ("CONFIG", "SET", "maxmemory", "0"),
    "DEBUG": ("DEBUG", "SLEEP", 0),
    "ACL LIST": ("ACL", "LIST"),
    "ACL WHOAMI": ("ACL", "WHOAMI"),
    "MODULE LIST": ("MODULE", "LIST"),
    "MONITOR": ("MONITOR",),
    "REPLICAOF": ("REPLICAOF", "127.0.0.1", 1),
    "SAVE": ("SAVE",),
    "BGSAVE": ("BGSAVE",),
    "SHUTDOWN": ("SHUTDOWN", "NOSAVE"),
    "OBJECT": ("OBJECT", "ENCODING", "rq:x"),
    "MEMORY": ("MEMORY", "USAGE", "rq:x"),
    "PUBLISH": ("PUBLISH", "rq:pubsub:acl-worker", "x"),
    "SPUBLISH": ("SPUBLISH", "rq:pubsub:acl-worker", "x"),
    "PSUBSCRIBE": ("PSUBSCRIBE", "*"),
    # keys outside RQ's and umevo's, and the trajectories written
    "SET other key": ("SET", "other:app:key", "x"),
    "GET other key": ("GET", "other:app:key"),
    "SET trajectory": ("SET", TRAJECTORY, "x"),  # read only: the coordinator's
    "DEL trajectory": ("DEL", TRAJECTORY),
}


@pytest.mark.parametrize("name", list(REFUSED))
def test_the_worker_account_is_refused(shared_acl_redis: int, name: str) -> None:
    command = REFUSED[name]
    admin = Redis.from_url(_url(COORDINATOR, shared_acl_redis))
    verdict = admin.execute_command("ACL", "DRYRUN", WORKER[0], *command)
    assert verdict != b"OK" and b"no permissions" in verdict, verdict
    worker = Redis.from_url(_url(WORKER, shared_acl_redis))
    # DEBUG is refused even before the ACL, by the server's enable-debug-command default.
    with pytest.raises(ResponseError if name == "DEBUG" else NoPermissionError):
        worker.execute_command(*command)
    assert worker.ping()  # the connection lives on: refused, not dropped


def test_the_worker_account_is_refused_rqs_shutdown_command_and_strangers_everything(
    shared_acl_redis: int,
) -> None:
    worker = Redis.from_url(_url(WORKER, shared_acl_redis))
    with pytest.raises(NoPermissionError):
        send_shutdown_command(worker, "acl-worker")  # RQ's command: a PUBLISH
    with pytest.raises((AuthenticationError, ResponseError)):
        Redis(port=shared_acl_redis).ping()  # no account: refused
    # What an ACL cannot stop: the worker may answer a job, truthfully or not.
    assert worker.rpush(RESULTS_KEY, "{}") >= 1
    admin = Redis.from_url(_url(COORDINATOR, shared_acl_redis))
    admin.delete(RESULTS_KEY)


def test_a_full_redis_refuses_writes_and_never_evicts_a_queued_job(acl_redis: int) -> None:
    admin = Redis.from_url(_url(COORDINATOR, acl_redis))
    config = admin.config_get("maxmemory*")
    assert int(config["maxmemory"]) > 0, "the recipe must bound Redis's memory"
    assert config["maxmemory-policy"] == "noeviction"
    admin.rpush(QUEUED, "job-queued-before")
    admin.hset("rq:job:job-queued-before", mapping={"status": "queued", "data": "x" * 1000})
    # A small bound (the recipe's 1 GB would take long to fill), the recipe's policy.
    admin.config_set("maxmemory", str(admin.info("memory")["used_memory"] + 2_000_000))
    worker = Redis.from_url(_url(WORKER, acl_redis))
    with pytest.raises(ResponseError, match="used memory > 'maxmemory'"):
        for n in range(1000):
            worker.rpush(RESULTS_KEY, f"{n}".ljust(100_000, "x"))
    assert admin.lrange(QUEUED, 0, -1) == [b"job-queued-before"]
    assert admin.hget("rq:job:job-queued-before", "status") == b"queued"
