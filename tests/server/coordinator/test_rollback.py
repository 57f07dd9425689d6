"""Rollback: when a worker identity is caught, the generations that used its results
unverified are computed again, and the run ends bit-identical to an honest one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.spec import ExperimentSpec
from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.rollback import state_before
from server.execution.batch import run_job
from server.execution.messages import BatchResult, EvaluationJob
from server.execution.signing import WorkerToken, new_token, sign
from server.storage import ExperimentStatus, SqlStorage, migrate
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from tests.e2e.support import SPEC, assert_same_run, reference_run, stored_run
from tests.server.coordinator.support import InProcessExecutor
from tests.worker.support import list_form

# Two elites, so that a value below a generation's best can still be carried unchanged.
ELITIST = SPEC | {"ga": SPEC["ga"] | {"elitism": 2}}


def _storage(tmp_path: Path) -> SqlStorage:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


def _issue(storage: SqlStorage, name: str) -> WorkerToken:
    token = new_token()
    storage.add_worker_identity(token.identity, name, token.secret, bytes(32).hex())
    return token


class Mallory(InProcessExecutor):
    """Batch 0 of every generation is alice's; batch 1 mallory answers first (alice's copy
    follows, stored only where mallory's is refused). Mallory is honest in generation 1 and
    in generation 2 raises her best individual to just below alice's best, the value that
    escapes the generation-best check but becomes the second elite. Generation 0 is alice's
    alone."""

    def __init__(self, alice: WorkerToken, mallory: WorkerToken) -> None:
        super().__init__()
        self.alice, self.mallory = alice, mallory
        self.forged = 0

    def submit(self, job: EvaluationJob) -> None:
        honest = run_job(job.to_json_dict(), "host:1")
        if job.batch == 1 and job.generation >= 1:
            self.outbox.append(sign(self._lie(job, honest), self.mallory))
        self.outbox.append(sign(honest, self.alice))

    def _lie(self, job: EvaluationJob, honest: dict[str, Any]) -> dict[str, Any]:
        if job.generation != 2:
            return honest
        spec = ExperimentSpec.model_validate(job.spec)
        alice = run_job(self._batch0(job, spec), "host:1")
        ceiling = float(max(BatchResult.model_validate(alice).fitness()))
        honest = list_form(honest)  # the lie, one individual at a time
        results = [dict(r) for r in honest["results"]]
        best = max(range(len(results)), key=lambda k: results[k]["fitness"])
        forged = np.nextafter(ceiling, 0.0) * 0.999
        copies = results[best]["copy_fitness"]
        scale = forged / sum(copies)
        results[best]["copy_fitness"] = [c * scale for c in copies]
        results[best]["fitness"] = float(sum(results[best]["copy_fitness"]))
        self.forged += 1
        return honest | {"results": results}

    def _batch0(self, job: EvaluationJob, spec: ExperimentSpec) -> dict[str, Any]:
        """Alice's batch 0 of the same generation, from the stored chromosomes."""
        assert self.storage is not None
        rows = self.storage.get_chromosomes(job.experiment_id, job.generation)[: job.first_index]
        return EvaluationJob.build(
            experiment_id=job.experiment_id,
            generation=job.generation,
            batch=0,
            first_index=0,
            attempt=1,
            spec=spec,
            generation_seed=job.generation_seed,
            chromosomes=rows,
        ).to_json_dict()

    storage: SqlStorage | None = None


# Held results (write-behind) are rolled back with the stored ones: the run is the same.
@pytest.mark.parametrize("write_behind_s", [0.0, 3600.0])
def test_a_caught_identity_rolls_the_run_back_to_its_first_unverified_generation(
    tmp_path: Path, write_behind_s: float
) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    experiment = storage.create_experiment(ELITIST, ELITIST["seed"], ELITIST["name"])
    executor = Mallory(alice, mallory)
    executor.storage = storage
    # No probation and no spot checks: only would-be bests and elites are re-evaluated, so
    # mallory's honest generation 1 is stored unverified and her forgery escapes until the
    # boundary of generation 2 checks its elites.
    config = CoordinatorConfig(
        batch_size=4,
        verify_results=True,
        verify_rate=0.0,
        verify_probation=0,
        write_behind_s=write_behind_s,
    )

    final = Coordinator(storage, executor, config).run_until_done(experiment.id, 120)

    assert final.status == ExperimentStatus.COMPLETED
    assert executor.forged >= 1
    assert_same_run(stored_run(storage, experiment.id), reference_run(ELITIST))
    (rollback,) = storage.rollbacks(experiment.id)
    assert (rollback.epoch, rollback.from_generation, rollback.reached_generation) == (1, 1, 2)
    assert rollback.identity == "mallory"
    assert "elite" in rollback.reason and "generations 1 to 2" in rollback.reason
    (caught,) = [i for i in storage.worker_identities() if i.name == "mallory"]
    assert caught.state == "quarantined"
    assert caught.quarantine_reason is not None
    assert caught.quarantine_reason.startswith(f"{VERIFICATION_FAILED}: elite")
    stored_by = {
        i.worker
        for g in range(len(reference_run(ELITIST)))
        for i in storage.get_individuals(experiment.id, g)
    }
    assert stored_by == {"alice"}  # mallory's honest generation 1 went with the rollback
    assert storage.count_rejected_total(reason_prefix=QUARANTINED_WORKER) >= 1
    assert storage.tainted_generation(experiment.id) is None


def test_the_ga_state_before_a_generation_is_rebuilt_from_the_stored_history(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    final = Coordinator(storage, _Honest(), CoordinatorConfig(batch_size=4)).run_until_done(
        experiment.id, 120
    )
    assert final.status == ExperimentStatus.COMPLETED
    spec = ExperimentSpec.model_validate(SPEC)
    state, best = state_before(storage, experiment.id, spec, SPEC["ga"]["generations"])
    assert state.generation == SPEC["ga"]["generations"] and state.stopped
    assert best is not None
    assert (best.fitness, best.generation, best.index) == (
        final.best_fitness,
        final.best_generation,
        final.best_individual,
    )
    assert state.to_dict() | {"parents": None, "parent_fitness": None} == (final.ga_state or {}) | {
        "parents": None,
        "parent_fitness": None,
    }


class _Honest(InProcessExecutor):
    def submit(self, job: EvaluationJob) -> None:
        self.outbox.append(run_job(job.to_json_dict(), "local:1"))
