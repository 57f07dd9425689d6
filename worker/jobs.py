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
from rq import get_current_job

from core.evaluation.evaluate import evaluate, prepare
from core.rng import generation_seed
from core.spec import ExperimentSpec
from server.execution.batch import evaluate_job, job_spec, worker_name
from server.execution.messages import (
    RESULTS_KEY,
    BatchFailure,
    EvaluationJob,
    check_results_key,
)

__all__ = [
    "RESULTS_KEY",
    "deferred_pushes",
    "evaluate_batch",
    "prepare_next_generation",
    "push_onto",
    "warm_up",
]

RESULTS_TTL_S = 86_400  # an unread results list expires a day after its last push

log = logging.getLogger(__name__)


def evaluate_batch(job: dict[str, Any], results_key: str = RESULTS_KEY) -> dict[str, Any]:
    """The RQ job: ``server.execution.batch.evaluate_job``, then push the result (or a
    ``BatchFailure``) onto ``results_key`` over the current RQ job's connection. Outside RQ
    nothing is pushed."""
    check_results_key(results_key)
    request = EvaluationJob.model_validate(job)  # unparseable: nothing to report the failure to
    name = worker_name()
    try:
        message = evaluate_job(request, name)
        text = _encode(message)
    except Exception as exc:
        failure = BatchFailure.for_job(request, name, exc).model_dump(mode="json")
        _push(results_key, _encode(failure))
        raise
    _push(results_key, text)
    _expect_next_generation(request)
    return message


# The spec and evaluation seed the next generation of the last job's run will most likely
# use, so that an idle worker can prepare for it (see `prepare_next_generation`).
_upcoming: list[tuple[ExperimentSpec, int]] = []


def _expect_next_generation(request: EvaluationJob) -> None:
    spec = job_spec(request)
    _upcoming[:] = [(spec, generation_seed(spec.seed, request.generation + 1))]


def prepare_next_generation() -> bool:
    """Compute ahead what the jobs of the next generation of the last job's run share: its
    moving obstacles' trajectory (~3 ms, otherwise paid at the start of each generation on
    every worker). For a worker with nothing queued: a job that arrives meanwhile waits at
    most that long and needs the same anyway. Only a cache is warmed, so a wrong guess costs
    nothing but the time. True if there was something to prepare."""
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
