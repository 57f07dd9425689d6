"""RQ job functions: module-level, JSON in and JSON out, thin wrappers over `core` calls.

``evaluate_batch`` is the only function a ``UmevoWorker`` runs. Besides returning its result
(which RQ stores on the job), it pushes the result JSON onto a Redis list, ``RESULTS_KEY``,
so the coordinator collects every batch with one blocking pop instead of polling each job.
``run_job`` is the same computation without Redis, for the local executor and tests.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from typing import Any

import numpy as np
from rq import get_current_job

from core.evaluation.evaluate import evaluate
from core.spec import ExperimentSpec
from server.execution.messages import (
    MAX_WORKER_LENGTH,
    RESULTS_KEY,
    BatchFailure,
    BatchResult,
    EvaluationJob,
    IndividualResult,
    check_results_key,
)

__all__ = ["RESULTS_KEY", "evaluate_batch", "run_job", "worker_name"]

RESULTS_TTL_S = 86_400  # an unread results list expires a day after its last push

log = logging.getLogger(__name__)


def worker_name() -> str:
    """``hostname:pid`` of this process, as recorded with each result."""
    return f"{socket.gethostname()}:{os.getpid()}"[:MAX_WORKER_LENGTH]


def run_job(job: dict[str, Any], worker_name: str) -> dict[str, Any]:
    """Evaluate an ``EvaluationJob`` dict; returns its ``BatchResult`` as a JSON dict."""
    return _evaluate(EvaluationJob.model_validate(job), worker_name)


def evaluate_batch(job: dict[str, Any], results_key: str = RESULTS_KEY) -> dict[str, Any]:
    """The RQ job: ``run_job``, then push the result (or a ``BatchFailure``) onto
    ``results_key`` over the current RQ job's connection. Outside RQ nothing is pushed."""
    check_results_key(results_key)
    request = EvaluationJob.model_validate(job)  # unparseable: nothing to report the failure to
    name = worker_name()
    try:
        message = _evaluate(request, name)
    except Exception as exc:
        _push(results_key, BatchFailure.for_job(request, name, exc).model_dump(mode="json"))
        raise
    _push(results_key, message)
    return message


def _evaluate(request: EvaluationJob, worker_name: str) -> dict[str, Any]:
    spec = ExperimentSpec.model_validate(request.spec)
    started = time.perf_counter()
    result = evaluate(spec, request.chromosome_array(), request.generation_seed)
    elapsed_s = time.perf_counter() - started
    names = result.termination_names()
    individuals = [
        IndividualResult(
            index=request.first_index + b,
            fitness=float(result.fitness[b]),
            copy_fitness=result.copy_fitness[b].tolist(),
            termination=names[b],
            termination_step=result.termination_step[b].tolist(),
            behaviour_share=result.behaviour_share[b].tolist(),
        )
        for b in range(request.n_chromosomes)
    ]
    return BatchResult(
        experiment_id=request.experiment_id,
        generation=request.generation,
        batch=request.batch,
        first_index=request.first_index,
        attempt=request.attempt,
        worker=worker_name,
        elapsed_s=elapsed_s,
        results=individuals,
    ).model_dump(mode="json")


def _push(results_key: str, message: dict[str, Any]) -> None:
    current = get_current_job()
    if current is None:
        return
    with current.connection.pipeline() as pipe:
        pipe.rpush(results_key, json.dumps(message, separators=(",", ":")))
        pipe.expire(results_key, RESULTS_TTL_S)
        pipe.execute()
    log.debug("pushed the result of %s onto %s", current.id, results_key)


def warm_up() -> None:
    """Load (or compile) the simulator's kernels now, so the first job pays nothing extra."""
    from core.evaluation.organiser import genome_layout

    spec = ExperimentSpec.model_validate({"evaluation": {"copies": 1, "steps": 2}})
    evaluate(spec, np.zeros((1, genome_layout(spec.organiser).n_genes)), 0)
