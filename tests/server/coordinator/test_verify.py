"""Verification by re-evaluation: which claims are checked (the would-be best so far and spot
checks), and that a forged self-consistent batch is caught and stored nowhere and its worker
quarantined. (Honest runs with verification on: tests/e2e/test_determinism.py.)"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from core.evaluation.organiser import genome_layout
from core.spec import ExperimentSpec
from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.verify import SpotChecks, Verifier, disagreement, rows_to_verify
from server.execution.batch import run_job
from server.execution.messages import BatchResult, EvaluationJob
from server.storage import ExperimentStatus, SqlStorage, migrate
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from tests.e2e.support import SPEC, assert_same_run, reference_run, stored_run
from tests.server.coordinator.support import InProcessExecutor
from tests.worker.support import list_form

KEY = bytes(range(32))


def test_a_spot_check_is_drawn_for_a_share_of_batches_close_to_the_rate() -> None:
    checks = SpotChecks(rate=0.05, key=KEY)
    picks = [
        checks.pick(f"umevo-e-g{g}-b{b}-a1", "w:1", 20, False)
        for g in range(200)
        for b in range(50)
    ]
    drawn = [p for p in picks if p is not None]
    assert 0.04 < len(drawn) / len(picks) < 0.06
    assert set(drawn) == set(range(20))  # any individual of the batch may be the one


def test_a_workers_first_batch_is_always_spot_checked_and_rate_zero_checks_none() -> None:
    checks = SpotChecks(rate=0.05, key=KEY)
    first = [checks.pick(f"umevo-e-g0-b{b}-a1", f"w:{b}", 7, True) for b in range(100)]
    assert all(p is not None and 0 <= p < 7 for p in first)
    off = SpotChecks(rate=0.0, key=KEY)
    assert all(off.pick(f"umevo-e-g0-b{b}-a1", "w:1", 7, True) is None for b in range(100))
    assert all(SpotChecks(1.0, KEY).pick(f"j{b}", "w:1", 7, False) is not None for b in range(100))


def test_spot_checks_are_a_function_of_the_secret_key_the_job_and_the_worker() -> None:
    jobs = [f"umevo-e-g{g}-b0-a1" for g in range(400)]
    one, again, other = SpotChecks(0.5, KEY), SpotChecks(0.5, KEY), SpotChecks(0.5, b"x" * 32)
    assert [one.pick(j, "w:1", 9, False) for j in jobs] == [
        again.pick(j, "w:1", 9, False) for j in jobs
    ]
    # Without the key (random per coordinator process) a worker cannot tell what is checked.
    assert [one.pick(j, "w:1", 9, False) for j in jobs] != [
        other.pick(j, "w:1", 9, False) for j in jobs
    ]
    assert [one.pick(j, "w:1", 9, False) for j in jobs] != [
        one.pick(j, "w:2", 9, False) for j in jobs
    ]
    with pytest.raises(ValueError, match=r"within 0\.\.1"):
        SpotChecks(1.5)


def test_the_batch_best_is_verified_when_it_reaches_the_record_and_the_spot_check_always() -> None:
    fitness = [1.0, 4.0, 2.0]
    assert rows_to_verify(fitness, None, None) == (1,)  # nothing stored yet: a new best
    assert rows_to_verify(fitness, 3.9, None) == (1,)
    assert rows_to_verify(fitness, 4.0, None) == (1,)  # a tie could be reported as the best
    assert rows_to_verify(fitness, 4.5, None) == ()
    assert rows_to_verify(fitness, 4.5, 2) == (2,)
    assert rows_to_verify(fitness, 1.0, 1) == (1,)
    assert rows_to_verify(fitness, 1.0, 0) == (0, 1)
    assert rows_to_verify(fitness, math.inf, None) == ()  # a complete generation


def _job(rows: int = 4) -> EvaluationJob:
    spec = ExperimentSpec.model_validate(SPEC)
    rng = np.random.default_rng(1)
    genes = rng.uniform(-1, 1, (rows, genome_layout(spec.organiser).n_genes))
    return EvaluationJob.build(
        experiment_id="exp-1",
        generation=0,
        batch=0,
        first_index=0,
        attempt=1,
        spec=spec,
        generation_seed=99,
        chromosomes=genes,
    )


def _forged(honest: dict[str, Any], position: int, fitness: float, worker: str) -> dict[str, Any]:
    """``honest`` with one individual's fitness replaced, every value still consistent."""
    honest = list_form(honest) if "arrays" in honest else honest
    results = list(honest["results"])
    copies = len(results[position]["copy_fitness"])
    results[position] = results[position] | {
        "fitness": fitness,
        "copy_fitness": [fitness / copies] * copies,
    }
    return honest | {"worker": worker, "results": results}


def test_re_evaluation_accepts_the_truth_and_names_what_a_forgery_changed() -> None:
    job = _job()
    spec = ExperimentSpec.model_validate(SPEC)
    honest = run_job(job.to_json_dict(), "honest:1")
    assert disagreement(spec, job, BatchResult.model_validate(honest), (0, 1, 2, 3)) is None
    forged = BatchResult.model_validate(_forged(honest, 2, 75.0, "mallory:1"))
    assert disagreement(spec, job, forged, (0, 1)) is None  # only what is checked counts
    problem = disagreement(spec, job, forged, (2,))
    assert problem is not None
    assert problem.startswith("individual 2: the result claims fitness=75.0, re-evaluating")
    shares = [dict(r) for r in list_form(honest)["results"]]
    shares[3]["behaviour_share"] = list(reversed(shares[3]["behaviour_share"]))
    moved = BatchResult.model_validate(list_form(honest) | {"results": shares})
    assert "behaviour_share" in str(disagreement(spec, job, moved, (3,)))


def test_a_quarantine_stored_by_another_coordinator_refuses_the_workers_results(
    tmp_path: Any,
) -> None:
    storage = _storage(tmp_path)
    storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"], experiment_id="exp-1")
    storage.quarantine_worker("exp-1", "mallory:1", 0, 3, f"{VERIFICATION_FAILED}: a lie")
    job = _job()
    honest = run_job(job.to_json_dict(), "honest:1")
    verifier = Verifier(storage, SpotChecks(0.0))  # a fresh coordinator: nothing in memory

    refused = verifier.refusal(
        job, BatchResult.model_validate(honest | {"worker": "mallory:1"}), lambda: None
    )
    assert refused is not None and refused.startswith(f"{QUARANTINED_WORKER} 'mallory:1'")
    assert "generation 0 batch 3" in refused
    assert verifier.refusal(job, BatchResult.model_validate(honest), lambda: None) is None
    assert verifier.verified == 1  # the honest batch's best, a new record: re-evaluated


class Forger(InProcessExecutor):
    """Runs each job in this process. Before generation 1's batch 0 it delivers a forged,
    self-consistent copy from "mallory:1" claiming fitness 75 (the attack), and from then on
    every result of mallory's is a copy of the honest one (which it must not get stored)."""

    def submit(self, job: EvaluationJob) -> None:
        honest = run_job(job.to_json_dict(), "honest:1")
        if (job.generation, job.batch, job.attempt) == (1, 0, 1):
            self.outbox.append(_forged(honest, 1, 75.0, "mallory:1"))
            self.mallory_sent += 1
        elif job.generation == 2 and job.attempt == 1:
            self.outbox.append(honest | {"worker": "mallory:1"})  # true, but quarantined
            self.mallory_sent += 1
        self.outbox.append(honest)

    mallory_sent = 0


def _storage(tmp_path: Any) -> SqlStorage:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


def test_a_forged_best_is_rejected_whole_and_its_worker_quarantined(tmp_path: Any) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(batch_size=3, verify_results=True, verify_rate=0.0)

    forger = Forger()
    final = Coordinator(storage, forger, config).run_until_done(experiment.id, 120)

    assert final.status == ExperimentStatus.COMPLETED
    reference = reference_run()
    assert_same_run(stored_run(storage, experiment.id), reference)
    assert final.best_fitness == max(float(f.max()) for _, f in reference)
    assert "mallory:1" not in {
        i.worker for g in range(len(reference)) for i in storage.get_individuals(experiment.id, g)
    }
    (quarantined,) = storage.quarantined_workers(experiment.id)
    assert (quarantined.worker, quarantined.generation, quarantined.batch) == ("mallory:1", 1, 0)
    assert quarantined.reason.startswith(f"{VERIFICATION_FAILED}: individual 1: the result")
    assert storage.count_rejected_total(reason_prefix=VERIFICATION_FAILED) == 1
    # Its later results, true or not, are refused, each one counted: at least one per batch
    # of generation 2 (a refused batch goes out again as it was, and mallory answers again).
    refused = storage.count_rejected_total(reason_prefix=QUARANTINED_WORKER)
    assert refused >= math.ceil(SPEC["ga"]["population_size"] / 3)
    assert storage.count_rejected(experiment.id) == refused + 1 == forger.mallory_sent
    # No attempt was spent on them: each batch's job went out again as it was.
    attempts = {
        t.attempts
        for g in range(len(reference))
        for t in storage.tasks_for_generation(experiment.id, g)
    }
    assert attempts == {1}


class Flooder(Forger):
    """Before generation 0's batch 0 comes in, ``forgeries`` (eight) forgeries of it under
    fresh names."""

    forgeries = 8

    def submit(self, job: EvaluationJob) -> None:
        honest = run_job(job.to_json_dict(), "honest:1")
        if (job.generation, job.batch) == (0, 0) and not self.outbox:
            self.outbox += [
                _forged(honest, 0, 75.0 + k, f"sybil-{k}:1") for k in range(self.forgeries)
            ]
        self.outbox.append(honest)


def test_a_flood_of_forgeries_under_fresh_names_spends_no_attempt_and_fails_nothing(
    tmp_path: Any,
) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(batch_size=3, max_attempts=5, verify_results=True)

    final = Coordinator(storage, Flooder(), config).run_until_done(experiment.id, 120)

    assert final.status == ExperimentStatus.COMPLETED  # more forgeries than attempts
    assert_same_run(stored_run(storage, experiment.id), reference_run())
    quarantined = storage.quarantined_workers(experiment.id)
    assert sorted(q.worker for q in quarantined) == [f"sybil-{k}:1" for k in range(8)]
    assert {t.attempts for t in storage.tasks_for_generation(experiment.id, 0)} == {1}
