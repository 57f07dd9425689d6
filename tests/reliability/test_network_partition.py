"""A worker on another host loses its network link mid-job (reliability scenario 12).

The "other host" is a network namespace of its own, joined to this one by a veth pair and
created and removed by the test. A private redis-server listens on loopback and on the host
end of the veth; the coordinator and a local worker use loopback, the remote worker the veth.
The link is cut by taking the host end down: the kernel silently drops what the remote worker
sends (no RST, no error), as in a real partition. Another worker recovers the cut-off batch
after its deadline, the run ends exactly as an undisturbed one, and once the link is back the
cut-off worker, with no other worker left, runs a second experiment on its own.

Two kinds of partition: a short one, after which the worker's TCP connection simply carries
on, and one that outlasts Redis's own keepalive, so that Redis has dropped the silent client
when the link returns and the worker's next packet meets a reset (a production Redis does that
after its tcp-keepalive of 300 s; here it is 1 s).
"""

from __future__ import annotations

import contextlib
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from redis import Redis
from redis.exceptions import RedisError
from rq import Worker
from rq.registry import StartedJobRegistry

from server.api.services.system import workers
from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.background import run_loop
from server.execution.messages import MAX_WORKER_LENGTH
from server.execution.rq_executor import RQExecutor
from server.settings import Settings
from server.storage import ExperimentRecord, ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.e2e.test_determinism import REPO_ROOT, _start_worker, _stop_workers
from tests.services import service_missing, tool_missing

pytestmark = pytest.mark.redis

# Batches of 2 x 8 robots x 40k steps: a few tenths of a second each, so a job can be caught
# running, and short enough that 3 x the expected run time stays under the deadline below.
EVALUATION = {"copies": 8, "steps": 40_000, "battery_life_s": 1e6, "moving_obstacles": 0}
SPEC: dict[str, Any] = {
    "name": "partition",
    "seed": 12,
    "ga": {"population_size": 8, "generations": 3},
    "evaluation": EVALUATION,
}
# Run by the cut-off worker alone once its link is back.
REJOIN_SPEC: dict[str, Any] = {
    "name": "after-partition",
    "seed": 13,
    "ga": {"population_size": 4, "generations": 2},
    "evaluation": EVALUATION,
}
CONFIG = CoordinatorConfig(batch_size=2, task_timeout_s=2.0, check_interval_s=0.05)
JOB_ID = re.compile(r"^umevo-(?P<experiment>.+)-g(?P<generation>\d+)-b(?P<batch>\d+)-a\d+$")


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10, check=False)


def _must(*args: str) -> None:
    done = _ip(*args)
    if done.returncode != 0:
        pytest.fail(f"`ip {' '.join(args)}` failed: {done.stderr.strip()}")


def _wait_for(condition: Callable[[], bool], timeout_s: float, what: str, poll_s: float) -> float:
    """Seconds until ``condition()`` held; fails the test naming ``what`` after ``timeout_s``."""
    started = time.monotonic()
    while not condition():
        if time.monotonic() - started > timeout_s:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(poll_s)
    return time.monotonic() - started


@dataclass
class Link:
    """A network namespace (the remote host) and the veth pair that joins it to this one."""

    netns: str
    host_if: str
    host_ip: str
    peer_ip: str

    def cut(self) -> None:
        _must("link", "set", self.host_if, "down")

    def restore(self) -> None:
        _must("link", "set", self.host_if, "up")

    def reachable(self, port: int) -> bool:
        """Whether a TCP connection from inside the namespace reaches ``port`` within 1 s."""
        probe = f"import socket; socket.create_connection(({self.host_ip!r}, {port}), 1)"
        command = ["ip", "netns", "exec", self.netns, sys.executable, "-c", probe]
        return subprocess.run(command, capture_output=True, timeout=30, check=False).returncode == 0


def _unused_subnet() -> tuple[str, str]:
    in_use = _ip("-o", "-4", "addr", "show").stdout + _ip("-4", "route", "show").stdout
    for _ in range(100):
        prefix = f"10.{random.randint(100, 250)}.{random.randint(0, 63) * 4}"
        if f"{prefix}." not in in_use:
            return f"{prefix}.1", f"{prefix}.2"
    pytest.fail("found no free 10.x.y.0/30 subnet for the veth pair")


@pytest.fixture
def link() -> Iterator[Link]:
    if shutil.which("ip") is None:
        tool_missing("ip", "iproute2", "no network namespace can be made")
    tag = uuid.uuid4().hex[:6]
    netns, host_if, peer_if = f"umevo-np-{tag}", f"uvh{tag}", f"uvp{tag}"
    added = _ip("netns", "add", netns)
    if added.returncode != 0:
        error = added.stderr.strip()
        if os.geteuid() != 0 or "not permitted" in error or "Permission denied" in error:
            service_missing(
                f"`ip netns add` is not permitted here ({error}); the test needs root or "
                "CAP_NET_ADMIN to make a network namespace"
            )
        pytest.fail(f"`ip netns add {netns}` failed: {error}")
    try:
        host_ip, peer_ip = _unused_subnet()
        _must("link", "add", host_if, "type", "veth", "peer", "name", peer_if, "netns", netns)
        _must("addr", "add", f"{host_ip}/30", "dev", host_if)
        _must("link", "set", host_if, "up")
        _must("-n", netns, "addr", "add", f"{peer_ip}/30", "dev", peer_if)
        _must("-n", netns, "link", "set", peer_if, "up")
        _must("-n", netns, "link", "set", "lo", "up")
        yield Link(netns=netns, host_if=host_if, host_ip=host_ip, peer_ip=peer_ip)
    finally:
        # Whatever still runs in the namespace was started by this test: end it first.
        for pid in _ip("netns", "pids", netns).stdout.split():
            with contextlib.suppress(ProcessLookupError, ValueError):
                os.kill(int(pid), signal.SIGKILL)
        _ip("link", "del", host_if)  # takes the peer with it, wherever it is
        _ip("netns", "del", netns)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Partition:
    """The private Redis, the coordinator thread and the workers of one test."""

    tmp: Path
    link: Link
    port: int
    redis_proc: subprocess.Popen[bytes]
    redis: Redis
    storage: SqlStorage
    tcp_keepalive_s: int
    queue: str = field(default_factory=lambda: f"umevo-partition-{uuid.uuid4().hex[:8]}")
    workers: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)
    stop: threading.Event = field(default_factory=threading.Event)
    thread: threading.Thread | None = None
    executor: RQExecutor | None = None

    @property
    def local_url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    @property
    def remote_url(self) -> str:
        return f"redis://{self.link.host_ip}:{self.port}/0"

    def start_local_worker(self, name: str) -> subprocess.Popen[bytes]:
        self.logs[name] = self.tmp / f"{name}.log"
        proc = _start_worker(self.local_url, self.queue, name, self.logs[name])
        self.workers[name] = proc
        return proc

    def start_remote_worker(self, name: str) -> subprocess.Popen[bytes]:
        """``umevo worker`` inside the namespace, reaching Redis over the veth only."""
        self.logs[name] = log = self.tmp / f"{name}.log"
        env = os.environ | {"UMEVO_REDIS_URL": self.remote_url, "UMEVO_QUEUE": self.queue}
        env.pop("UMEVO_DATABASE_URL", None)  # workers need only Redis
        command = [sys.executable, "-m", "server.cli.main", "worker", "--name", name]
        with log.open("wb") as out:
            proc = subprocess.Popen(
                ["ip", "netns", "exec", self.link.netns, *command],
                cwd=REPO_ROOT,
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self.workers[name] = proc
        return proc

    def remote_clients(self) -> int:
        """Connections Redis holds from the remote worker's address."""
        clients = self.redis.client_list()
        return sum(1 for c in clients if c["addr"].rsplit(":", 1)[0] == self.link.peer_ip)

    def registered(self, name: str) -> bool:
        return any(w.name == name for w in Worker.all(connection=self.redis))

    def started_jobs(self) -> list[str]:
        return list(StartedJobRegistry(self.queue, connection=self.redis).get_job_ids())

    def start_coordinator(self) -> None:
        self.executor = RQExecutor(
            self.local_url, queue=self.queue, results_key=f"umevo:results:{self.queue}"
        )
        coordinator = Coordinator(self.storage, self.executor, CONFIG)
        self.thread = threading.Thread(target=run_loop, args=(coordinator, self.stop), daemon=True)
        self.thread.start()

    def status(self, experiment: ExperimentRecord) -> ExperimentStatus:
        return self.storage.get_experiment(experiment.id).status

    def evaluations(self, experiment: ExperimentRecord) -> int:
        """Individuals of the experiment with a stored fitness."""
        return sum(g.evaluations for g in self.storage.generation_history(experiment.id))

    def logs_tail(self) -> str:
        return "\n".join(f"--- {n}\n{p.read_text()[-2000:]}" for n, p in self.logs.items())


# Redis's tcp-keepalive, s: 300 (its default) keeps a silent client for minutes, 1 drops it
# within seconds of the cut.
KEEPS_CLIENTS, DROPS_SILENT_CLIENTS = 300, 1


@pytest.fixture
def partition(request: pytest.FixtureRequest, link: Link, tmp_path: Path) -> Iterator[Partition]:
    tcp_keepalive_s = int(request.param)
    if shutil.which("redis-server") is None:
        tool_missing("redis-server", "redis-server", "the test cannot run a Redis of its own")
    url = f"sqlite:///{tmp_path / 'partition.sqlite'}"
    migrate.upgrade(url)
    port = _free_port()
    redis_proc = subprocess.Popen(
        [
            "redis-server",
            "--port",
            str(port),
            "--bind",
            "127.0.0.1",
            link.host_ip,
            "--protected-mode",  # the remote worker connects from another address
            "no",
            "--tcp-keepalive",
            str(tcp_keepalive_s),
            "--save",
            "",
            "--appendonly",
            "no",
            "--dir",
            str(tmp_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    redis = Redis.from_url(f"redis://127.0.0.1:{port}/0", socket_timeout=5)

    def up() -> bool:
        try:
            return bool(redis.ping())
        except RedisError:
            return False

    p = Partition(
        tmp=tmp_path,
        link=link,
        port=port,
        redis_proc=redis_proc,
        redis=redis,
        storage=SqlStorage.from_url(url),
        tcp_keepalive_s=tcp_keepalive_s,
    )
    try:
        _wait_for(up, 10, f"the private redis-server to answer on port {port}", 0.05)
        yield p
    finally:
        p.stop.set()
        if p.thread is not None:
            p.thread.join(30)
        if p.executor is not None:
            p.executor.close()
        for proc in p.workers.values():
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGCONT)  # a stopped worker must be able to stop
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in p.workers.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        redis.close()
        redis_proc.kill()
        redis_proc.wait()


def _worker_field(proc: subprocess.Popen[bytes]) -> str:
    """What a worker process records with each result (``server.execution.batch.worker_name``)."""
    return f"{socket.gethostname()}:{proc.pid}"[:MAX_WORKER_LENGTH]


def _batch_of(job_id: str) -> tuple[str, int, int]:
    match = JOB_ID.match(job_id)
    assert match is not None, f"unexpected RQ job id {job_id!r}"
    return match["experiment"], int(match["generation"]), int(match["batch"])


def _evaluated_by(p: Partition, experiment_id: str, generation: int, batch: int) -> set[str]:
    """Workers that stored fitness for the batch's individuals (empty while none has)."""
    task = p.storage.tasks_for_generation(experiment_id, generation)[batch]
    individuals = p.storage.get_individuals(experiment_id, generation)
    return {
        i.worker or "?"
        for i in individuals[task.first_index : task.stop_index]
        if i.fitness is not None
    }


def _catch_mid_job(p: Partition, name: str) -> tuple[str, int, int]:
    """Freeze the (only) worker ``name`` while it holds a job whose result has not been
    delivered; return that batch (experiment id, generation, batch). The worker stays frozen."""
    proc = p.workers[name]
    for _ in range(100):
        _wait_for(lambda: bool(p.started_jobs()), 60, f"{name} to start a job", 0.001)
        os.killpg(proc.pid, signal.SIGSTOP)
        jobs = p.started_jobs()
        if jobs:
            batch = _batch_of(jobs[0])
            time.sleep(0.3)  # a result pushed just before the stop would be stored by now
            if not _evaluated_by(p, *batch):
                return batch
        os.killpg(proc.pid, signal.SIGCONT)  # it finished between our look and the signal
    pytest.fail(f"could not catch {name} in the middle of a job")


def _assert_one_row_each(p: Partition, experiment: ExperimentRecord, spec: dict[str, Any]) -> None:
    ga = spec["ga"]
    history = p.storage.generation_history(experiment.id)
    assert [g.generation for g in history] == list(range(ga["generations"]))
    for g in range(ga["generations"]):
        indices = [i.index for i in p.storage.get_individuals(experiment.id, g)]
        assert indices == list(range(ga["population_size"])), f"generation {g}: {indices}"


@pytest.mark.parametrize(
    "partition",
    [KEEPS_CLIENTS, DROPS_SILENT_CLIENTS],
    ids=["connection-survives", "redis-drops-the-silent-client"],
    indirect=True,
)
def test_worker_cut_off_mid_job_is_recovered_and_rejoins(partition: Partition) -> None:
    p = partition
    remote = p.start_remote_worker("remote")
    _wait_for(
        lambda: p.registered("remote"),
        30,
        f"the worker in namespace {p.link.netns} to register over {p.link.host_ip}; logs:\n"
        + p.logs_tail(),
        0.1,
    )
    first = p.storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    p.start_coordinator()
    cut_batch = _catch_mid_job(p, "remote")
    assert cut_batch[0] == first.id

    p.link.cut()  # the remote worker resumes its job with a dead network
    cut_at = time.monotonic()
    os.killpg(remote.pid, signal.SIGCONT)
    local = p.start_local_worker("local")
    _wait_for(
        lambda: p.registered("local"),
        30,
        "the local worker to register; logs:\n" + p.logs_tail(),
        0.02,
    )
    rescuer_s = time.monotonic() - cut_at
    _wait_for(
        lambda: bool(_evaluated_by(p, *cut_batch)),
        30,
        f"another worker to store the cut-off batch {cut_batch}; logs:\n" + p.logs_tail(),
        0.02,
    )
    recovery_s = time.monotonic() - cut_at
    _wait_for(
        lambda: p.status(first) == ExperimentStatus.COMPLETED,
        40,
        "the first experiment to complete while the link is down; logs:\n" + p.logs_tail(),
        0.05,
    )
    completed_s = time.monotonic() - cut_at
    assert not p.link.reachable(p.port), "Redis is still reachable from the cut-off namespace"
    assert remote.poll() is None, "the cut-off worker died:\n" + p.logs_tail()
    assert _evaluated_by(p, *cut_batch) == {_worker_field(local)}
    _, generation, batch = cut_batch
    cut_task = p.storage.tasks_for_generation(first.id, generation)[batch]
    assert cut_task.attempts >= 2, "the cut-off batch was never re-dispatched"
    _stop_workers([local], [p.logs["local"]])  # from now on only the cut-off worker is left
    if p.tcp_keepalive_s == DROPS_SILENT_CLIENTS:
        _wait_for(
            lambda: p.remote_clients() == 0,
            20,
            f"Redis to drop the silent connections from {p.link.peer_ip}",
            0.1,
        )
    else:
        assert p.remote_clients() > 0, "Redis dropped the cut-off worker's connections"

    p.link.restore()
    restored_at, restored_wall = time.monotonic(), datetime.now(UTC)
    _wait_for(
        lambda: p.link.reachable(p.port),
        15,
        f"Redis to be reachable again from namespace {p.link.netns}",
        0.05,
    )
    second = p.storage.create_experiment(REJOIN_SPEC, REJOIN_SPEC["seed"], REJOIN_SPEC["name"])
    first_result_s = _wait_for(
        lambda: p.evaluations(second) > 0,
        45,
        "the cut-off worker, alone once its link was back, to store a result of the second "
        "experiment; logs:\n" + p.logs_tail(),
        0.02,
    )
    _wait_for(
        lambda: p.status(second) == ExperimentStatus.COMPLETED,
        45,
        "the cut-off worker, alone once its link was back, to run the second experiment; "
        "logs:\n" + p.logs_tail(),
        0.05,
    )
    rejoin_s = time.monotonic() - restored_at
    print(
        f"cut-off batch recovered {recovery_s:.2f} s after the cut (the other worker was up "
        f"after {rescuer_s:.2f} s), first run done after "
        f"{completed_s:.2f} s; link back: first result of the cut-off worker after "
        f"{first_result_s:.2f} s, second run done after {rejoin_s:.2f} s"
    )

    assert_same_run(stored_run(p.storage, first.id), reference_run(SPEC))
    _assert_one_row_each(p, first, SPEC)
    assert_same_run(stored_run(p.storage, second.id), reference_run(REJOIN_SPEC))
    _assert_one_row_each(p, second, REJOIN_SPEC)
    evaluated_by = {
        i.worker
        for g in range(REJOIN_SPEC["ga"]["generations"])
        for i in p.storage.get_individuals(second.id, g)
    }
    assert evaluated_by == {_worker_field(remote)}, "the second run was not the cut-off worker's"
    # What GET /workers reports: the cut-off worker, with a heartbeat from after the link's return.
    listed = workers(p.storage, Settings(redis_url=p.local_url)).workers
    heartbeats = [
        w.last_heartbeat for w in listed if w.name == "remote" or w.name.startswith("remote-")
    ]
    assert any(h is not None and h >= restored_wall for h in heartbeats), (
        f"GET /workers shows no heartbeat of the cut-off worker since the link came back: {listed}"
    )
