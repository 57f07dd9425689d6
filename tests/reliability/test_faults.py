"""Faults survived with nothing lost: each scenario ends with exactly the result of an
undisturbed run of the same spec (determinism makes that checkable bit for bit)."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from server.coordinator import CoordinatorConfig
from server.storage import ExperimentStatus
from tests.e2e.support import assert_same_run, reference_run, stored_run
from tests.reliability.conftest import FAULT_SPEC, Cluster

pytestmark = pytest.mark.redis

# Short deadlines so that recovery happens within the test's patience.
FAST = CoordinatorConfig(batch_size=2, task_timeout_s=1.5, check_interval_s=0.05)


@pytest.fixture(scope="module")
def undisturbed():
    return reference_run(FAULT_SPEC)


def _attempts(cluster: Cluster) -> list[int]:
    return [
        t.attempts
        for g in range(FAULT_SPEC["ga"]["generations"])
        for t in cluster.storage.tasks_for_generation(cluster.experiment.id, g)
    ]


def test_sigkilled_worker_mid_job_is_redispatched_and_nothing_is_lost(cluster, undisturbed):
    cluster.start_worker("doomed", freeze_on_first_job=True)
    cluster.run_coordinator(FAST)
    cluster.wait_frozen("doomed")  # stopped while it holds a job
    os.kill(cluster.workers["doomed"].pid, signal.SIGKILL)
    cluster.start_worker("rescuer")
    final = cluster.finish()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), undisturbed)
    assert max(_attempts(cluster)) >= 2, "the killed worker's batch was never re-dispatched"


def test_late_duplicate_from_a_stopped_worker_is_ignored(cluster, undisturbed):
    cluster.start_worker("sleepy", freeze_on_first_job=True)
    cluster.run_coordinator(FAST)
    job_id = cluster.wait_frozen("sleepy")  # stopped while it holds this job
    generation = int(job_id.rsplit("-g", 1)[1].split("-")[0])
    cluster.start_worker("rescuer")
    # Once another worker has finished the frozen batch's generation, wake the stale worker:
    # it completes its old job and delivers a late duplicate while the run still goes on.
    cluster.wait_for(
        lambda: (
            cluster.storage.get_experiment(cluster.experiment.id).current_generation > generation
        ),
        60,
        "the rescuer to finish the generation",
        0.01,
    )
    os.kill(cluster.workers["sleepy"].pid, signal.SIGCONT)
    final = cluster.finish()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), undisturbed)
    assert max(_attempts(cluster)) >= 2
    cluster.wait_for(
        lambda: f"Job OK ({job_id})" in cluster.logs["sleepy"].read_text(),
        30,
        "the late job to be delivered",
        0.05,
    )


def test_redis_flushed_mid_generation_redispatches_from_the_database(cluster, undisturbed):
    cluster.run_coordinator(FAST)  # no worker yet: the first jobs wait in the queue
    cluster.wait_for(
        lambda: cluster.redis.llen(f"rq:queue:{cluster.queue}") > 0, 30, "queued jobs", 0.01
    )
    cluster.redis.flushdb()  # Redis forgets every job; the database does not
    cluster.start_worker("after-flush")
    final = cluster.finish()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), undisturbed)
    assert max(_attempts(cluster)) >= 2


def test_malformed_results_are_rejected_counted_and_never_stored(cluster, undisturbed):
    cluster.run_coordinator(FAST)
    cluster.wait_for(
        lambda: cluster.redis.llen(f"rq:queue:{cluster.queue}") > 0, 30, "queued jobs", 0.01
    )
    results_key = f"umevo:results:{cluster.queue}"
    ids = {
        "experiment_id": cluster.experiment.id,
        "generation": 0,
        "batch": 0,
        "first_index": 0,
        "attempt": 1,
    }
    copies = FAULT_SPEC["evaluation"]["copies"]
    good_individual = {
        "index": 0,
        "fitness": 1.0,
        "copy_fitness": [0.5] * copies,
        "termination": ["running"] * copies,
        "termination_step": [-1] * copies,
        "behaviour_share": [0.25] * 4,
    }
    malformed = [
        '{"experiment_id": "not json',  # not JSON
        json.dumps(
            ids
            | {
                "worker": "evil",
                "elapsed_s": 0.1,
                "results": [good_individual | {"fitness": float("nan")}],
            }
        ),
        json.dumps(
            ids | {"worker": "evil", "elapsed_s": 0.1, "results": [good_individual]}
        ),  # 1 of 2
        json.dumps(
            ids | {"worker": "evil", "elapsed_s": 0.1, "results": [good_individual] * 2, "extra": 1}
        ),
        json.dumps(
            ids
            | {
                "worker": "evil",
                "elapsed_s": 0.1,
                "results": [good_individual, good_individual | {"index": 1, "fitness": 99.0}],
            }
        ),
    ]
    for message in malformed:
        cluster.redis.rpush(results_key, message)
    cluster.start_worker("honest")
    final = cluster.finish()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), undisturbed)
    assert cluster.storage.count_rejected(cluster.experiment.id) >= 1


def test_a_backlog_is_waited_for_not_redispatched(cluster, undisturbed):
    """Jobs that sit in the queue past their deadline (no worker free yet: a busy weekend
    of experiments) get a new deadline, not a duplicate; no attempt is spent on them."""
    cluster.run_coordinator(
        CoordinatorConfig(batch_size=2, task_timeout_s=0.3, check_interval_s=0.05)
    )
    cluster.wait_for(
        lambda: cluster.redis.llen(f"rq:queue:{cluster.queue}") > 0, 30, "queued jobs", 0.01
    )
    time.sleep(1.5)  # five deadlines pass while the jobs wait for a worker
    waited = cluster.storage.tasks_for_generation(cluster.experiment.id, 0)
    assert [t.attempts for t in waited] == [1] * len(waited), "waiting jobs were sent again"
    # (Once a worker runs them, a job that starts and then overruns 0.3 s may be re-sent:
    # that is the deadline doing its job, so only the waiting phase is checked.)
    cluster.start_worker("late")
    final = cluster.finish()
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(cluster.storage, cluster.experiment.id), undisturbed)
