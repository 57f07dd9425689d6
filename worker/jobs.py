"""RQ job functions: module-level, JSON in and JSON out, a thin wrapper over the batch.

``evaluate_batch`` is the only function a ``UmevoWorker`` runs: the computation of
``server.execution.batch`` (which the local executor runs too), and besides returning its
result (which RQ stores on the job), a push of the result JSON onto a Redis list,
``RESULTS_KEY``, so the coordinator collects every batch with one blocking pop instead of
polling each job.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np
from redis.exceptions import RedisError
from rq import get_current_job

from core.evaluation.evaluate import evaluate, prepare, provide_trajectory, trajectory_shape
from core.rng import generation_seed
from core.spec import ExperimentSpec
from server.execution.batch import evaluate_job, job_spec, worker_name
from server.execution.messages import (
    RESULTS_KEY,
    BatchFailure,
    EvaluationJob,
    check_results_key,
)
from server.execution.signing import WorkerToken, sign
from server.execution.trajectories import trajectory_digest, trajectory_poses

__all__ = [
    "RESULTS_KEY",
    "deferred_pushes",
    "evaluate_batch",
    "has_upcoming",
    "prefetched_trajectory",
    "prepare_next_generation",
    "push_onto",
    "use_token",
    "wanted_trajectory",
    "warm_up",
]

RESULTS_TTL_S = 86_400  # an unread results list expires a day after its last push

# The worker identity this process signs its results as (`use_token`); None: unsigned.
_token: list[WorkerToken] = []


def use_token(token: WorkerToken | None) -> None:
    """Sign every result and failure this process sends from now on with ``token`` (the
    worker identity an operator issued: `server.execution.signing`); None: send them unsigned."""
    _token[:] = [] if token is None else [token]


def _signed(message: dict[str, Any]) -> dict[str, Any]:
    return sign(message, _token[0]) if _token else message


log = logging.getLogger(__name__)


def evaluate_batch(
    job: dict[str, Any], results_key: str = RESULTS_KEY, trajectory: str | None = None
) -> dict[str, Any]:
    """The RQ job: ``server.execution.batch.evaluate_job``, then push the result (or a
    ``BatchFailure``) onto ``results_key`` over the current RQ job's connection. Outside RQ
    nothing is pushed.

    ``trajectory``: the Redis key under which the coordinator left the generation's moving
    obstacles' trajectory (`server.execution.trajectories`), used instead of computing it
    where it is there and its bytes match the digest its name carries."""
    check_results_key(results_key)
    request = EvaluationJob.model_validate(job)  # unparseable: nothing to report the failure to
    name = worker_name()
    try:
        carried = trajectory is not None and _receive_trajectory(request, trajectory)
        message = _signed(evaluate_job(request, name))
        text = _encode(message)
    except Exception as exc:
        failure = BatchFailure.for_job(request, name, exc).model_dump(mode="json")
        _push(results_key, _encode(_signed(failure)))
        raise
    _push(results_key, text)
    if carried:  # the next generation's will come with its jobs too: nothing to prepare
        _upcoming.clear()
    else:
        _expect_next_generation(request)
    return message


def _receive_trajectory(request: EvaluationJob, key: str) -> bool:
    """Fetch the trajectory under ``key`` for the request's generation and hand it to the
    evaluation (`core.evaluation.evaluate.provide_trajectory`); False, with nothing changed,
    where it is not there, does not match its key's digest or does not fit the spec: the
    evaluation then computes its own, as it would with no key. Outside RQ: False."""
    current = get_current_job()
    if current is None or trajectory_digest(key) is None:
        return False
    spec = job_spec(request)
    memo = (key, spec, request.generation_seed)
    if memo in _received:
        return True
    fetched = _prefetched.get()
    raw: object
    if fetched is not None and fetched[0] == key:
        raw = fetched[1]  # read in the job's start transaction (`wanted_trajectory`)
    else:
        try:
            raw = current.connection.get(key)
        except RedisError as exc:  # e.g. an account that may not read it: compute it instead
            log.warning("could not read the trajectory under %r (%s); computing it", key, exc)
            return False
    poses = trajectory_poses(key, raw, trajectory_shape(spec)) if isinstance(raw, bytes) else None
    if poses is None:
        log.info("no usable trajectory under %r; computing it", key)
        return False
    provide_trajectory(spec, request.generation_seed, poses)
    _received[memo] = None
    while len(_received) > _RECEIVED_KEPT:
        del _received[next(iter(_received))]
    return True


# (key, spec, seed) of the trajectories this process was given already (the last few, oldest
# first): a generation's later jobs on this worker need not fetch it again.
_received: dict[tuple[str, ExperimentSpec, int], None] = {}
_RECEIVED_KEPT = 8

# Set while a `UmevoWorker` runs a job whose trajectory its start transaction read
# (`prefetched_trajectory`): (key, the bytes under it, or None if there were none).
_prefetched: ContextVar[tuple[str, bytes | None] | None] = ContextVar(
    "umevo_prefetched", default=None
)


def wanted_trajectory(kwargs: object) -> str | None:
    """The trajectory key a job's keyword arguments name, if this process has not received
    it yet: a `UmevoWorker` reads it in the job's start transaction rather than in a round
    trip of its own (`prefetched_trajectory`). None if there is none to read."""
    key = kwargs.get("trajectory") if isinstance(kwargs, dict) else None
    if not isinstance(key, str) or trajectory_digest(key) is None:
        return None
    return None if any(received == key for received, _, _ in _received) else key


@contextmanager
def prefetched_trajectory(key: str | None, raw: object) -> Iterator[None]:
    """Inside, the job's trajectory under ``key`` is ``raw`` (what its start transaction
    read; anything but bytes: not there) instead of a read of its own."""
    if key is None:
        yield
        return
    token = _prefetched.set((key, raw if isinstance(raw, bytes) else None))
    try:
        yield
    finally:
        _prefetched.reset(token)


# The spec and evaluation seed the next generation of the last job's run will most likely
# use, so that an idle worker can prepare for it (see `prepare_next_generation`).
_upcoming: list[tuple[ExperimentSpec, int]] = []


def _expect_next_generation(request: EvaluationJob) -> None:
    spec = job_spec(request)
    _upcoming[:] = [(spec, generation_seed(spec.seed, request.generation + 1))]


def has_upcoming() -> bool:
    """Whether `prepare_next_generation` has something to compute."""
    return bool(_upcoming)


def prepare_next_generation() -> bool:
    """Compute ahead what the jobs of the next generation of the last job's run share: its
    moving obstacles' trajectory (~3 ms, otherwise paid at the start of each generation on
    every worker), unless that job's came carried from the coordinator (then the next
    generation's will too). For a worker with nothing queued: a job that arrives meanwhile
    waits at most that long and needs the same anyway. Only a cache is warmed, so a wrong
    guess costs nothing but the time. True if there was something to prepare."""
    if not _upcoming:
        return False
    spec, seed = _upcoming.pop()
    prepare(spec, seed)
    return True


def _encode(message: dict[str, Any]) -> str:
    """JSON text; NaN or infinity raise ValueError (a result must be finite)."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


# Set while a `UmevoWorker` runs a job (`deferred_pushes`): the job's pushes wait there for
# the worker's finishing transaction (`worker.lifecycle.finish`), one round trip with RQ's
# bookkeeping. Under any other RQ worker a push goes out at once.
_deferred: ContextVar[list[tuple[str, str]] | None] = ContextVar("umevo_deferred", default=None)


@contextmanager
def deferred_pushes() -> Iterator[list[tuple[str, str]]]:
    """Collect the (results key, text) pushes of the job run inside, instead of sending them."""
    pushes: list[tuple[str, str]] = []
    token = _deferred.set(pushes)
    try:
        yield pushes
    finally:
        _deferred.reset(token)


def push_onto(pipe: Any, pushes: list[tuple[str, str]]) -> None:
    """Queue the pushes on a Redis pipeline, each results list expiring a day after it."""
    for results_key, text in pushes:
        pipe.rpush(results_key, text)
        pipe.expire(results_key, RESULTS_TTL_S)


def _push(results_key: str, text: str) -> None:
    deferred = _deferred.get()
    if deferred is not None:
        deferred.append((results_key, text))
        return
    current = get_current_job()
    if current is None:
        return
    with current.connection.pipeline() as pipe:
        push_onto(pipe, [(results_key, text)])
        pipe.execute()
    log.debug("pushed the result of %s onto %s", current.id, results_key)


def warm_up() -> None:
    """Load (or compile) the simulator's kernels now, so the first job pays nothing extra."""
    from core.evaluation.organiser import genome_layout

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 2}})
    evaluate(spec, np.zeros((1, genome_layout(spec.organiser).n_genes)), 0)
