"""A worker's heartbeat: it goes on while a long batch evaluates in the worker's own process,
and a worker that stops beating is dead within three beats: gone from the live workers, and
the job it took counted lost (`server.execution.rq_workers`), while a live worker's is not."""

from __future__ import annotations

import time
from datetime import datetime
from typing import Any

import numpy as np

from core.evaluation.evaluate import evaluate
from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from server.execution.rq_workers import live_workers, lost_jobs
from tests.services import deadline_s
from tests.worker.support import RedisSandbox
from worker.worker import STALE_BEATS, UmevoWorker

BEAT_S = 0.1  # short for the tests, and yet a key lives 0.3 s: enough for a loaded machine


def _worker(sandbox: RedisSandbox, name: str) -> UmevoWorker:
    worker = UmevoWorker(
        [sandbox.queue],
        name=f"{name}-{sandbox.token}",
        connection=sandbox.connection,
        heartbeat_s=BEAT_S,
    )
    worker.register_birth()
    return worker


#: No moving obstacles and a battery that outlasts the run: the robots of ``LONG_ROW`` (a
#: controller that keeps clear of the walls) never stop early, so the batch is always
#: 64 x 4 x 30,000 robot steps, about 1.5 s alone on a 2-core machine and longer under load.
LONG_SPEC = ExperimentSpec.model_validate(
    {"evaluation": {"copies": 4, "steps": 30_000, "battery_life_s": 1e6, "moving_obstacles": 0}}
)
LONG_ROW = np.random.default_rng(1).uniform(-1, 1, genome_layout(LONG_SPEC.organiser).n_genes)


def test_the_worker_beats_while_a_long_batch_evaluates_in_its_process(
    redis_sandbox: RedisSandbox,
) -> None:
    rows = np.repeat(LONG_ROW[None, :], 64, axis=0)
    evaluate(LONG_SPEC, rows[:1, :], 0)  # compiled or loaded before counting
    worker = _worker(redis_sandbox, "busy")
    beats: list[datetime] = []
    original = worker._beat

    def counted(pipe: Any) -> None:
        original(pipe)
        assert worker.last_heartbeat is not None
        beats.append(worker.last_heartbeat)

    worker._beat = counted  # type: ignore[method-assign]
    try:
        before = len(beats)
        result = evaluate(LONG_SPEC, rows, 0)  # one call into the simulator's kernel
        during = len(beats) - before
        assert (result.termination_step == -1).all(), "a robot stopped early: the batch is short"
        # Beats are at least BEAT_S apart, so STALE_BEATS + 1 of them inside the call mean it
        # outlasted the key's life (STALE_BEATS beats): without them the key would have
        # expired meanwhile. A kernel holding the GIL would let no beat through at all.
        assert during >= STALE_BEATS + 1, f"{during} beats during the batch"
        assert worker.name in [w.name for w in live_workers(redis_sandbox.connection)]
    finally:
        worker.register_death()


def test_a_worker_that_stops_beating_is_dead_within_three_beats_and_its_job_lost(
    redis_sandbox: RedisSandbox,
) -> None:
    alive, doomed = _worker(redis_sandbox, "alive"), _worker(redis_sandbox, "doomed")
    connection = redis_sandbox.connection
    jobs = {w: f"job-{w.name}" for w in (alive, doomed)}
    for worker, job_id in jobs.items():  # each has taken a job (as a UmevoWorker names it)
        connection.hset(
            f"rq:job:{job_id}", mapping={"status": "started", "worker_name": worker.name}
        )
    try:
        assert lost_jobs(connection, list(jobs.values())) == []
        doomed._stop_beats.set()  # as if SIGKILLed: nothing beats for it any more
        deadline = time.monotonic() + deadline_s(30 * STALE_BEATS * BEAT_S)
        while doomed.name in [w.name for w in live_workers(connection)]:
            assert time.monotonic() < deadline, "the silent worker still counts as live"
            time.sleep(BEAT_S)
        assert [w.name for w in live_workers(connection)] == [alive.name]
        assert lost_jobs(connection, list(jobs.values())) == [jobs[doomed]]
        connection.hset(f"rq:job:{jobs[doomed]}", "status", "finished")
        assert lost_jobs(connection, list(jobs.values())) == []  # a finished job is not lost
    finally:
        alive.register_death()
        connection.delete(*(f"rq:job:{job_id}" for job_id in jobs.values()))


def test_a_key_brought_back_without_its_birth_is_registered_again_by_the_next_beat(
    redis_sandbox: RedisSandbox,
) -> None:
    """After a cut-off worker's key expired, RQ's own beat inside a job's pipeline recreates it
    with a few fields and no birth; the worker still works, so it must be listed again."""
    worker = _worker(redis_sandbox, "cutoff")
    connection = redis_sandbox.connection
    try:
        worker._stop_beats.set()  # the link is down: nothing beats
        worker._beats.join(timeout=5.0)
        connection.delete(worker.key)  # its TTL ran out meanwhile
        with connection.pipeline() as pipe:  # the link is back: RQ beats within its pipeline
            worker.heartbeat(pipeline=pipe)
            pipe.hset(worker.key, "state", "busy")
            pipe.execute()
        assert worker.name not in [w.name for w in live_workers(connection)]
        worker._stop_beats.clear()
        worker.heartbeat()  # the heartbeat thread's next beat
        assert worker.name in [w.name for w in live_workers(connection)]
    finally:
        worker.register_death()
