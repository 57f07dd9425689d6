"""One evaluation batch, computed: an ``EvaluationJob`` dict in, its ``BatchResult`` dict out.

The computation both executors share, below both: the local executor calls :func:`run_job`
in its processes (or inline), and the RQ job ``worker.jobs.evaluate_batch`` wraps it with the
push of the result onto Redis. Each result is a pure function of the job (spec, chromosomes,
generation seed), whichever ran it.
"""

from __future__ import annotations

import json
import os
import socket
import time
from functools import lru_cache
from typing import Any

from core.evaluation.evaluate import evaluate, prepare
from core.spec import ExperimentSpec
from server.execution.messages import MAX_WORKER_LENGTH, EvaluationJob
from server.execution.result_arrays import ResultArrays

__all__ = ["evaluate_job", "job_spec", "run_job", "worker_name"]


def worker_name() -> str:
    """``hostname:pid`` of this process, as recorded with each result."""
    return f"{socket.gethostname()}:{os.getpid()}"[:MAX_WORKER_LENGTH]


def run_job(job: dict[str, Any], worker_name: str) -> dict[str, Any]:
    """Evaluate an ``EvaluationJob`` dict; returns its ``BatchResult`` as a JSON dict."""
    return evaluate_job(EvaluationJob.model_validate(job), worker_name)


def evaluate_job(request: EvaluationJob, worker_name: str) -> dict[str, Any]:
    """The ``BatchResult`` of the job as its JSON dict, built directly, its individuals as
    `ResultArrays` (one base64 string, not a JSON object each): what
    ``BatchResult(...).model_dump(mode="json")`` gives, for a fraction of the cost. The
    coordinator validates it as ``BatchResult`` (and tests check the two agree)."""
    spec = job_spec(request)
    chromosomes = request.chromosome_array()
    started = time.perf_counter()
    prepare(spec, request.generation_seed)  # the trajectory: shared by the generation's jobs
    cpu_started = time.thread_time()  # the simulator's kernels run in this thread
    result = evaluate(spec, chromosomes, request.generation_seed)
    evaluation_cpu_s = time.thread_time() - cpu_started
    elapsed_s = time.perf_counter() - started
    arrays = ResultArrays.encode(
        result.fitness,
        result.copy_fitness,
        result.behaviour_share,
        result.termination_step,
        result.termination,
    )
    return {
        "experiment_id": request.experiment_id,
        "generation": request.generation,
        "batch": request.batch,
        "first_index": request.first_index,
        "attempt": request.attempt,
        "epoch": request.epoch,
        "worker": worker_name,
        "elapsed_s": elapsed_s,
        "evaluation_cpu_s": evaluation_cpu_s,
        "arrays": arrays,
    }


def job_spec(request: EvaluationJob) -> ExperimentSpec:
    """The job's validated spec, once per distinct spec (every job of a run carries the same)."""
    return _spec_of(json.dumps(request.spec, sort_keys=True))


@lru_cache(maxsize=8)
def _spec_of(spec_json: str) -> ExperimentSpec:
    spec = ExperimentSpec.model_validate_json(spec_json)
    # A job carries the full model_dump of its spec. A field it lacks would be filled by
    # today's default, which may not be the model it was built for (a job queued before a
    # default changed, e.g. the second-edition model of migration 0004): refused, so the
    # coordinator sends the batch again from the stored, migrated spec.
    missing = _missing_fields(json.loads(spec_json), spec.model_dump(mode="json"))
    if missing:
        raise ValueError(
            f"the job's spec lacks {', '.join(missing)}: it was built by an older version and "
            "would be evaluated under today's defaults; the coordinator sends the batch again "
            "from the stored spec (migrated by 'umevo db upgrade')"
        )
    return spec


def _missing_fields(given: Any, complete: Any, prefix: str = "") -> list[str]:
    """Dotted names of the fields of `complete` that `given` does not hold."""
    if not isinstance(complete, dict) or not isinstance(given, dict):
        return []
    missing = []
    for key, value in complete.items():
        if key not in given:
            missing.append(f"{prefix}{key}")
        else:
            missing += _missing_fields(given[key], value, f"{prefix}{key}.")
    return missing
