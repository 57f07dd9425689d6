"""Which jobs a `worker.worker.UmevoWorker` refuses to run: anyone who can write to Redis can
plant a job, so nothing in a job hash is trusted."""

from __future__ import annotations

from rq.exceptions import DeserializationError
from rq.job import Job

__all__ = ["ALLOWED_FUNCTIONS", "ALLOWED_KWARGS", "refusal"]

ALLOWED_FUNCTIONS = frozenset({"worker.jobs.evaluate_batch"})
ALLOWED_KWARGS = frozenset({"results_key", "trajectory"})


def refusal(job: Job) -> str | None:
    """Why ``job`` must not run, or None if it may."""
    try:
        func_name, instance, args, kwargs = job.func_name, job.instance, job.args, job.kwargs
    except DeserializationError:
        return "its payload is not valid JSON (a pickled or corrupt job); nothing was run"
    if func_name not in ALLOWED_FUNCTIONS:
        return f"function {func_name!r} is not in the allowlist {sorted(ALLOWED_FUNCTIONS)}"
    if instance is not None:
        return "it calls a method on an instance; only module-level functions run"
    if len(args) != 1 or not isinstance(args[0], dict):
        return "it must be called with exactly one JSON object (the EvaluationJob)"
    if not isinstance(kwargs, dict) or set(kwargs) - ALLOWED_KWARGS:
        return f"it passes keyword arguments other than {sorted(ALLOWED_KWARGS)}"
    callbacks = [
        job._success_callback_name,
        job._failure_callback_name,
        job._stopped_callback_name,
    ]
    if any(callbacks):
        return f"it names callbacks {[c for c in callbacks if c]}; callbacks are not allowed"
    if job.webhooks:
        return "it names webhooks; webhooks are not allowed"
    if job.repeats_left:
        return "it asks to be repeated; evaluation jobs run once"
    return None
