"""A completed experiment that used results of a worker identity caught later is reopened
from its first affected generation and computed again, ending bit-identical to an honest
run (`server.coordinator.reopen`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from server.coordinator import Coordinator, CoordinatorConfig
from server.coordinator.trust import Sender
from server.execution.batch import run_job
from server.execution.messages import EvaluationJob
from server.execution.signing import WorkerToken, new_token, sign
from server.storage import ExperimentStatus, SqlStorage, migrate
from server.storage.records import VERIFICATION_FAILED
from tests.e2e.support import SPEC, reference_run, stored_run
from tests.server.coordinator.support import InProcessExecutor
from tests.worker.support import list_form

# No probation and no spot checks: only would-be bests and elites are re-evaluated, so
# mallory's lowered values (never a best nor an elite) are stored unverified.
CONFIG = CoordinatorConfig(batch_size=4, verify_results=True, verify_rate=0.0, verify_probation=0)


def _storage(tmp_path: Path) -> SqlStorage:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


def _issue(storage: SqlStorage, name: str) -> WorkerToken:
    token = new_token()
    storage.add_worker_identity(token.identity, name, token.secret, bytes(32).hex())
    return token


class Deflating(InProcessExecutor):
    """Alice answers every batch honestly; mallory answers batch 1 first, lowering by 20 %
    the lowest positive value of it (a value no check looks at: neither a best nor an
    elite). Alice's copy follows, stored only where mallory's is refused."""

    def __init__(self, alice: WorkerToken, mallory: WorkerToken) -> None:
        super().__init__()
        self.alice, self.mallory = alice, mallory
        self.lies = 0

    def submit(self, job: EvaluationJob) -> None:
        honest = run_job(job.to_json_dict(), "host:1")
        if job.batch == 1:
            self.outbox.append(sign(self._lie(honest), self.mallory))
        self.outbox.append(sign(honest, self.alice))

    def _lie(self, honest: dict[str, Any]) -> dict[str, Any]:
        honest = list_form(honest)  # the lie, one individual at a time
        results = [dict(r) for r in honest["results"]]
        positive = [k for k, r in enumerate(results) if r["fitness"] > 0]
        if not positive:
            return honest
        low = min(positive, key=lambda k: results[k]["fitness"])
        results[low]["copy_fitness"] = [c * 0.8 for c in results[low]["copy_fitness"]]
        results[low]["fitness"] = float(sum(results[low]["copy_fitness"]))
        self.lies += 1
        return honest | {"results": results}


def _differs(storage: SqlStorage, experiment_id: str) -> bool:
    stored, reference = stored_run(storage, experiment_id), reference_run(SPEC)
    return len(stored) != len(reference) or any(
        (a[0] != b[0]).any() or (a[1] != b[1]).any()
        for a, b in zip(stored, reference, strict=False)
    )


def test_a_completed_run_is_reopened_when_a_contributor_is_caught_and_ends_as_the_honest_run(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    executor = Deflating(alice, mallory)
    first = Coordinator(storage, executor, CONFIG).run_until_done(experiment.id, 120)
    assert first.status == ExperimentStatus.COMPLETED
    assert executor.lies >= 1 and _differs(storage, experiment.id)  # the lies were stored
    assert storage.tainted_completed() == ()  # nobody caught yet

    # Mallory is caught elsewhere (another experiment, another process): only storage says so.
    storage.quarantine_identity(
        mallory.identity, f"{VERIFICATION_FAILED}: caught in another run", trust_cap=0
    )
    assert storage.tainted_completed() == (experiment.id,)

    final = Coordinator(storage, executor, CONFIG).run_until_done(experiment.id, 120)

    assert final.status == ExperimentStatus.COMPLETED
    assert not _differs(storage, experiment.id)  # bit for bit the honest reference
    (rollback,) = storage.rollbacks(experiment.id)
    assert rollback.reopened and rollback.identity == "mallory"
    assert (rollback.from_generation, rollback.reached_generation) == (0, len(reference_run()))
    assert "after the experiment completed" in rollback.reason
    assert "caught in another run" in rollback.reason
    stored_by = {
        i.worker
        for g in range(len(reference_run()))
        for i in storage.get_individuals(experiment.id, g)
    }
    assert stored_by == {"alice"}
    assert storage.tainted_completed() == ()


def test_the_coordinator_that_catches_an_identity_reopens_the_completed_runs_it_fed(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    done = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    executor = Deflating(alice, mallory)
    coordinator = Coordinator(storage, executor, CONFIG)
    assert coordinator.run_until_done(done.id, 120).status == ExperimentStatus.COMPLETED
    assert _differs(storage, done.id)
    assert coordinator._verifier is not None
    coordinator._verifier.identities.quarantine(
        Sender("mallory", mallory.identity), f"{VERIFICATION_FAILED}: caught here", trust_cap=0
    )

    coordinator.step()  # the next step reopens it, and starts computing it again

    reopened = storage.get_experiment(done.id)
    assert reopened.status == ExperimentStatus.RUNNING and reopened.finished_at is None
    assert reopened.current_generation < len(reference_run())
    assert [(r.from_generation, r.reopened) for r in storage.rollbacks(done.id)] == [(0, True)]
    final = coordinator.run_until_done(done.id, 120)
    assert final.status == ExperimentStatus.COMPLETED and not _differs(storage, done.id)
    assert [r.reopened for r in storage.rollbacks(done.id)] == [True]


def test_a_completed_run_without_a_caught_contributor_is_left_alone(tmp_path: Path) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    _issue(storage, "eve")
    done = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    coordinator = Coordinator(storage, Deflating(alice, mallory), CONFIG)
    before = coordinator.run_until_done(done.id, 120)
    (eve,) = [i for i in storage.worker_identities() if i.name == "eve"]
    storage.quarantine_identity(eve.id, f"{VERIFICATION_FAILED}: eve's lie", trust_cap=0)

    Coordinator(storage, Deflating(alice, mallory), CONFIG).step()

    after = storage.get_experiment(done.id)
    assert after.status == ExperimentStatus.COMPLETED and storage.rollbacks(done.id) == ()
    assert (after.current_generation, after.best_fitness) == (
        before.current_generation,
        before.best_fitness,
    )
