"""`UmevoWorker` runs only `worker.jobs.evaluate_batch` and survives whatever is planted.

One burst-mode worker subprocess works through a queue holding planted jobs and two genuine
ones; each test then checks one thing that run proves. A control run shows that a plain RQ
worker *does* run the planted job, so the "nothing ran" assertions are not vacuous.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from redis import Redis
from rq import Queue
from rq.callbacks import Callback
from rq.job import Job, JobStatus
from rq.registry import FailedJobRegistry
from rq.serializers import JSONSerializer
from rq.utils import now, utcformat

from server.execution.rq_executor import EVALUATE_FUNCTION
from server.execution.validate import validate_result
from tests.worker.markers import MARKER_DIR_ENV
from tests.worker.support import (
    RedisSandbox,
    chromosomes,
    make_job,
    open_sandbox,
    run_worker_process,
    tiny_spec,
)
from worker.worker import UmevoWorker, refusal

pytestmark = pytest.mark.redis

CALLBACK = "tests.worker.markers.touch_marker"


class MkdirOnUnpickle:
    """Unpickling this calls ``os.mkdir(path)``: what a hostile pickle could do."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return (os.mkdir, (self.path,))


def plant_hash(sandbox: RedisSandbox, job_id: str, fields: dict[str, str | bytes]) -> None:
    """Write a job hash and queue its id, as anyone with Redis access could."""
    hash_fields: dict[Any, Any] = {
        "origin": sandbox.queue,
        "status": "queued",
        "created_at": utcformat(now()),
        "description": job_id,
        **fields,
    }
    sandbox.connection.hset(Job.key_for(job_id), mapping=hash_fields)
    sandbox.connection.rpush(f"rq:queue:{sandbox.queue}", job_id)


@dataclass(frozen=True)
class PlantedRun:
    sandbox: RedisSandbox
    markers: Path
    worker: subprocess.CompletedProcess[str]
    ids: dict[str, str]
    valid_job: Any
    results: list[object]

    def job(self, name: str) -> Job:
        return Job.fetch(
            self.ids[name], connection=self.sandbox.connection, serializer=JSONSerializer
        )

    def failure_text(self, name: str) -> str:
        result = self.job(name).latest_result()
        assert result is not None and result.exc_string is not None
        return result.exc_string

    def failed_ids(self) -> list[str]:
        registry = FailedJobRegistry(self.sandbox.queue, connection=self.sandbox.connection)
        return registry.get_job_ids()


@pytest.fixture(scope="module")
def planted(tmp_path_factory: pytest.TempPathFactory) -> Iterator[PlantedRun]:
    for sandbox in open_sandbox():
        markers = tmp_path_factory.mktemp("markers")
        token = sandbox.token
        ids = {
            name: f"{name}-{token}"
            for name in ("forbidden", "callback", "pickled", "unreadable", "failing", "valid")
        }
        queue = Queue(sandbox.queue, connection=sandbox.connection, serializer=JSONSerializer)
        spec = tiny_spec()
        valid_job = make_job(spec, chromosomes(spec, 2), experiment_id=sandbox.experiment_id)
        keyword = {"results_key": sandbox.results_key}

        queue.enqueue_call(
            "os.system", args=(f"touch {markers / 'system-ran'}",), job_id=ids["forbidden"]
        )
        queue.enqueue_call(
            EVALUATE_FUNCTION,
            args=(valid_job.model_dump(mode="json"),),
            kwargs=keyword,
            on_success=Callback(CALLBACK),
            on_failure=Callback(CALLBACK),
            job_id=ids["callback"],
        )
        evil: tuple[object, ...] = (
            EVALUATE_FUNCTION,
            None,
            (MkdirOnUnpickle(str(markers / "unpickled")),),
            {},
        )
        plant_hash(sandbox, ids["pickled"], {"data": pickle.dumps(evil)})
        payload = json.dumps([EVALUATE_FUNCTION, None, [{}], {}])
        plant_hash(sandbox, ids["unreadable"], {"data": payload, "created_at": "not a date"})
        failing = make_job(spec, np.zeros((1, 3)), experiment_id=sandbox.experiment_id, batch=1)
        queue.enqueue_call(
            EVALUATE_FUNCTION,
            args=(failing.model_dump(mode="json"),),
            kwargs=keyword,
            job_id=ids["failing"],
        )
        queue.enqueue_call(
            EVALUATE_FUNCTION,
            args=(valid_job.model_dump(mode="json"),),
            kwargs=keyword,
            job_id=ids["valid"],
        )

        worker = run_worker_process(sandbox, env={MARKER_DIR_ENV: str(markers)})
        raw = sandbox.connection.lrange(sandbox.results_key, 0, -1)
        yield PlantedRun(sandbox, markers, worker, ids, valid_job, [json.loads(r) for r in raw])


def test_a_function_outside_the_allowlist_never_runs(planted: PlantedRun) -> None:
    assert not (planted.markers / "system-ran").exists()
    assert planted.job("forbidden").get_status() == JobStatus.FAILED
    assert planted.ids["forbidden"] in planted.failed_ids()
    assert "'os.system' is not in the allowlist" in planted.failure_text("forbidden")


def test_a_planted_callback_never_runs(planted: PlantedRun) -> None:
    assert not (planted.markers / "callback-ran").exists()
    assert planted.job("callback").get_status() == JobStatus.FAILED
    assert "callbacks are not allowed" in planted.failure_text("callback")


def test_a_pickled_payload_is_never_unpickled(planted: PlantedRun) -> None:
    assert not (planted.markers / "unpickled").exists()
    assert planted.job("pickled").get_status() == JobStatus.FAILED
    assert planted.ids["pickled"] in planted.failed_ids()
    assert "not valid JSON" in planted.failure_text("pickled")


def test_an_unreadable_job_hash_is_marked_failed(planted: PlantedRun) -> None:
    key = Job.key_for(planted.ids["unreadable"])
    assert planted.sandbox.connection.hget(key, "status") == b"failed"
    assert planted.ids["unreadable"] in planted.failed_ids()
    assert "cannot be read" in planted.worker.stderr


def test_the_worker_survives_and_runs_the_genuine_job(planted: PlantedRun) -> None:
    assert planted.worker.returncode == 0, planted.worker.stderr
    assert "unhandled exception" not in planted.worker.stderr
    assert planted.job("valid").get_status() == JobStatus.FINISHED
    genuine = [r for r in planted.results if isinstance(r, dict) and r.get("batch") == 0]
    assert len(genuine) == 1, planted.results
    result = validate_result(planted.valid_job, genuine[0])
    assert result.model_dump(mode="json", exclude_none=True) == planted.job("valid").return_value()
    assert planted.sandbox.connection.llen(f"rq:queue:{planted.sandbox.queue}") == 0


def test_a_failing_evaluation_pushes_a_failure_report(planted: PlantedRun) -> None:
    assert planted.job("failing").get_status() == JobStatus.FAILED
    failures = [r for r in planted.results if isinstance(r, dict) and r.get("batch") == 1]
    assert len(failures) == 1
    assert "ValueError" in failures[0]["error"]
    assert failures[0]["worker"].rsplit(":", 1)[1].isdigit()


def test_control_a_plain_rq_worker_would_run_the_planted_job(
    redis_sandbox: RedisSandbox, tmp_path: Path
) -> None:
    queue = Queue(
        redis_sandbox.queue, connection=redis_sandbox.connection, serializer=JSONSerializer
    )
    queue.enqueue_call(
        "os.system",
        args=(f"touch {tmp_path / 'system-ran'}",),
        job_id=f"control-{redis_sandbox.token}",
    )
    # RQ's own job handling, without its pubsub listener: that thread sleeps 60 s between
    # reads, and closing it on exit waited for the wake-up (the test took 62 s one run in
    # three; UmevoWorker.subscribe shortens the sleep for the same reason).
    code = (
        "import sys\n"
        "from redis import Redis\n"
        "from rq import SimpleWorker\n"
        "class PlainWorker(SimpleWorker):\n"
        "    def subscribe(self): pass\n"
        "    def unsubscribe(self): pass\n"
        "PlainWorker([sys.argv[2]], connection=Redis.from_url(sys.argv[1]),"
        " serializer='json', name=sys.argv[3]).work(burst=True)\n"
    )
    worker = run_worker_process(redis_sandbox, code=code, role="plain")
    assert worker.returncode == 0, worker.stderr
    assert (tmp_path / "system-ran").exists()


def test_control_the_planted_pickle_is_hostile(tmp_path: Path) -> None:
    target = tmp_path / "unpickled"
    pickle.loads(pickle.dumps(MkdirOnUnpickle(str(target))))
    assert target.is_dir()


def _job(**options: Any) -> Job:
    connection = Redis()  # never contacted: the jobs are only built in memory
    args = options.pop("args", ({"experiment_id": "exp"},))
    func = options.pop("func", EVALUATE_FUNCTION)
    return Job.create(func, args=args, connection=connection, serializer=JSONSerializer, **options)


@pytest.mark.parametrize(
    ("options", "reason"),
    [
        pytest.param({"func": "os.system", "args": ("true",)}, "allowlist", id="other function"),
        pytest.param({"func": "worker.jobs.run_job"}, "allowlist", id="unlisted worker function"),
        pytest.param({"args": ({}, {})}, "exactly one JSON object", id="two arguments"),
        pytest.param({"args": ("text",)}, "exactly one JSON object", id="not an object"),
        pytest.param({"kwargs": {"worker_name": "x"}}, "keyword arguments", id="other kwargs"),
        pytest.param({"on_failure": Callback(CALLBACK)}, "callbacks", id="failure callback"),
        pytest.param({"on_success": Callback(CALLBACK)}, "callbacks", id="success callback"),
    ],
)
def test_refusal_names_the_reason(options: dict[str, Any], reason: str) -> None:
    found = refusal(_job(**options))
    assert found is not None and reason in found


def test_refusal_allows_the_genuine_call() -> None:
    assert refusal(_job(kwargs={"results_key": "umevo:results"})) is None


@pytest.mark.parametrize("serializer", ["pickle", "rq.serializers.DefaultSerializer"])
def test_worker_refuses_other_serializers(serializer: str) -> None:
    with pytest.raises(ValueError, match="JSON serializer only"):
        UmevoWorker(["umevo"], connection=Redis(), serializer=serializer)


def test_run_worker_reconnects_when_rqs_loop_returns_without_a_stop_request(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """RQ's work loop returns (instead of raising) on a Redis timeout, as after a long network
    partition; the worker must reconnect then, and end only on a stop request, even one that
    reached an earlier worker of the loop (RQ's signal handlers stay bound to the first)."""
    import worker.worker as module

    workers: list[Any] = []

    class FakeWorker:
        stop_event: threading.Event | None = None

        def __init__(
            self, queues: list[str], name: str | None, connection: Any, heartbeat_s: float
        ) -> None:
            self.name = name
            workers.append(self)

        def stop_beating(self) -> None:
            pass

        def work(self, burst: bool, logging_level: str) -> bool:
            if len(workers) == 3:  # SIGTERM arrives, handled by the first worker's handler
                first = workers[0].stop_event
                assert first is not None
                first.set()
            return len(workers) == 2  # only the second loop processed a job

    monkeypatch.setattr(module, "UmevoWorker", FakeWorker)
    monkeypatch.setattr(module.worker.jobs, "warm_up", lambda: None)
    assert module.run_worker("redis://127.0.0.1:1/0", name="w", reconnect_s=0.0) is True
    assert [w.name for w in workers] == ["w", "w-1", "w-2"]


def test_a_stop_request_to_an_idle_worker_is_recorded_for_the_process(
    redis_sandbox: RedisSandbox,
) -> None:
    from rq.exceptions import StopRequested

    from worker.worker import UmevoWorker

    idle = UmevoWorker(
        [redis_sandbox.queue],
        name=f"idle-{redis_sandbox.token}",
        connection=redis_sandbox.connection,
    )
    idle.stop_event = threading.Event()
    with pytest.raises(StopRequested):  # RQ's way of leaving an idle worker's wait
        idle.request_stop(signal.SIGTERM, None)
    assert idle.stop_event.is_set()
