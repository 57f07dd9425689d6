"""A forged result, as anyone who can write to Redis can push one: self-consistent, for a
pending job, under a made-up worker name. A real `umevo serve` (its embedded coordinator
dispatching to RQ) and a real `umevo worker`; the forger only writes to Redis."""

from __future__ import annotations

import json
import os
import signal
import socket
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.coordinator import CoordinatorConfig
from server.execution.messages import RESULTS_KEY
from server.storage import ExperimentStatus
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.reliability.conftest import FAULT_SPEC, LONG_S, REDIS_URL, Cluster
from tests.serving import free_port, start_serve, stop, wait_until_serving

pytestmark = pytest.mark.redis

COPIES = FAULT_SPEC["evaluation"]["copies"]


def _forged(
    experiment_id: str,
    batch: int,
    fitness: float,
    generation: int = 0,
    worker: str = "mallory:1",
) -> str:
    """Mallory's answer to batch ``batch`` (2 individuals) of a generation: every individual
    travelled ``fitness`` metres, and every number agrees with every other, as validation
    wants (sum of the copies, names, steps, a distribution of behaviour shares)."""
    individual = {
        "fitness": fitness,
        "copy_fitness": [fitness / COPIES] * COPIES,
        "termination": ["running"] * COPIES,
        "termination_step": [-1] * COPIES,
        "behaviour_share": [0.25] * 4,
    }
    first = 2 * batch
    return json.dumps(
        {
            "experiment_id": experiment_id,
            "generation": generation,
            "batch": batch,
            "first_index": first,
            "attempt": 1,
            "worker": worker,
            "elapsed_s": 0.5,
            "results": [individual | {"index": first + k} for k in range(2)],
        }
    )


def _serve(cluster: Cluster) -> tuple[Any, str, Path]:
    port = free_port()
    log = cluster.tmp / "serve.log"
    env = {
        "UMEVO_DATABASE_URL": cluster.storage_url,
        "UMEVO_REDIS_URL": REDIS_URL,
        "UMEVO_QUEUE": cluster.queue,
        "UMEVO_BATCH_SIZE": "2",
        "UMEVO_TASK_TIMEOUT_S": "2",
    }
    process = start_serve(cluster.tmp / "data", port, log, env)
    url = f"http://127.0.0.1:{port}"
    wait_until_serving(url, process, log)
    return process, url, log


def test_a_forged_result_is_rejected_its_worker_quarantined_and_the_run_undisturbed(
    cluster: Cluster,
) -> None:
    experiment_id = cluster.experiment.id
    serve, url, log = _serve(cluster)
    try:
        # No worker yet: generation 0's jobs wait in the queue, and mallory answers two.
        cluster.wait_for(
            lambda: cluster.redis.llen(f"rq:queue:{cluster.queue}") > 0, 60, "queued jobs", 0.01
        )
        cluster.redis.rpush(RESULTS_KEY, _forged(experiment_id, 0, 75.0))  # a record best
        cluster.redis.rpush(RESULTS_KEY, _forged(experiment_id, 1, 0.01))  # a plausible low
        cluster.wait_for(
            lambda: cluster.storage.count_rejected_total() == 2, 60, "both to be refused", 0.05
        )
        cluster.start_worker("honest")
        cluster.wait_for(
            lambda: (
                cluster.storage.get_experiment(experiment_id).status == ExperimentStatus.COMPLETED
            ),
            120,
            f"the run to complete; server log:\n{log.read_text()[-3000:]}",
            0.1,
        )
        experiment = httpx.get(f"{url}/experiments/{experiment_id}").json()
        best = httpx.get(f"{url}/experiments/{experiment_id}/best").json()
        workers = httpx.get(f"{url}/workers").json()
        metrics = httpx.get(f"{url}/metrics").text
    finally:
        stop(serve)

    reference = reference_run(FAULT_SPEC)
    assert_same_run(stored_run(cluster.storage, experiment_id), reference)
    true_best = max(float(f.max()) for _, f in reference)
    assert experiment["best_fitness"] == true_best != 75.0
    assert best["fitness"] == true_best
    assert experiment["rejected_results"] == 2
    stored_by = {
        i.worker
        for g in range(len(reference))
        for i in cluster.storage.get_individuals(experiment_id, g)
    }
    assert "mallory:1" not in stored_by
    # A forgery spends none of a batch's attempts (flooding them cannot fail the run).
    tasks = [
        t
        for g in range(len(reference))
        for t in cluster.storage.tasks_for_generation(experiment_id, g)
    ]
    assert {t.attempts for t in tasks} == {1}
    # The record best was re-evaluated and disproved; the low one came from a worker
    # quarantined by then, and was refused unchecked.
    rejected = {r.batch: r.reason for r in cluster.storage.rejected_results(experiment_id)}
    assert rejected[0].startswith(f"{VERIFICATION_FAILED}: individual 0: the result claims")
    assert rejected[1].startswith(f"{QUARANTINED_WORKER} 'mallory:1'")
    (quarantine,) = workers["quarantined"]
    assert quarantine["worker"] == "mallory:1" and quarantine["experiment_id"] == experiment_id
    assert (quarantine["generation"], quarantine["batch"]) == (0, 0)
    assert "fitness=75.0" in quarantine["reason"]
    assert workers["kind"] == "rq" and not any(w["quarantined"] for w in workers["workers"])
    assert 'umevo_rejected_results_total{reason="verification"} 1.0\n' in metrics
    assert 'umevo_rejected_results_total{reason="quarantined"} 1.0\n' in metrics
    assert "umevo_quarantined_workers 1.0\n" in metrics


def test_the_batch_a_quarantined_worker_holds_is_sent_again_at_once(cluster: Cluster) -> None:
    """A forgery in the name of a live worker (names are claimed, not proven) quarantines that
    worker: the batch it is running goes out again at once, not at its deadline."""
    cluster.start_worker("impersonated", freeze_on_first_job=True)
    cluster.run_coordinator(
        CoordinatorConfig(
            batch_size=2, task_timeout_s=LONG_S, check_interval_s=0.05, verify_results=True
        )
    )
    held = cluster.wait_frozen("impersonated")  # stopped while it holds this job
    generation, batch = (int(part[1:]) for part in held.split("-")[-3:-1])
    name = f"{socket.gethostname()}:{cluster.workers['impersonated'].pid}"
    other = (batch + 1) % (FAULT_SPEC["ga"]["population_size"] // 2)
    forged = _forged(cluster.experiment.id, other, 75.0, generation, worker=name)
    cluster.redis.rpush(f"umevo:results:{cluster.queue}", forged)

    def attempts() -> int:
        tasks = cluster.storage.tasks_for_generation(cluster.experiment.id, generation)
        return next(t.attempts for t in tasks if t.batch == batch)

    cluster.wait_for(lambda: attempts() >= 2, 30, f"{held} to be sent again", 0.02)
    # Stopped by its operator once /workers shows it; a rescuer finishes long before any
    # deadline (LONG_S) could have recovered the held batch.
    os.kill(cluster.workers["impersonated"].pid, signal.SIGKILL)
    cluster.start_worker("rescuer")
    final = cluster.finish(timeout_s=120)

    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), reference_run(FAULT_SPEC))
    (quarantine,) = cluster.storage.quarantined_workers(cluster.experiment.id)
    assert (quarantine.worker, quarantine.generation, quarantine.batch) == (name, generation, other)
    assert attempts() == 2
