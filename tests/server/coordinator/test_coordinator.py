"""How the coordinator uses storage: one look and one write per generation boundary, not one
per result, no reads of what it stored itself, and no record per individual; with the run
still bit-identical to the reference."""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import pytest

from core.evaluation.organiser import genome_layout
from core.ga import ask, initial_state, tell
from core.spec import ExperimentSpec
from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.batch import run_job
from server.execution.local import LocalExecutor
from server.execution.messages import EvaluationJob
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.e2e.support import SPEC, assert_same_run, reference_run, stored_run
from tests.server.coordinator.support import InProcessExecutor
from tests.worker.support import list_form

real_sleep = time.sleep


class CountingStorage(SqlStorage):
    """SqlStorage that counts the calls made to it while counting is on."""

    counting = False
    calls: Counter[str]

    def __getattribute__(self, name: str) -> Any:
        attribute = super().__getattribute__(name)
        if name.startswith("_") or not callable(attribute) or not self.counting:
            return attribute

        def counted(*args: Any, **kwargs: Any) -> Any:
            self.calls[name] += 1
            return attribute(*args, **kwargs)

        return counted


def migrated_sqlite(tmp_path: Any) -> str:
    """The URL of a fresh SQLite database in `tmp_path`, migrated to the current schema."""
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return url


@pytest.mark.parametrize("write_behind_s", [3600.0, 0.0])
@pytest.mark.parametrize("batch_size", [3, 8])
def test_a_generation_boundary_costs_one_write_and_no_look_whatever_the_number_of_jobs(
    tmp_path: Any, batch_size: int, write_behind_s: float
) -> None:
    storage = CountingStorage.from_url(migrated_sqlite(tmp_path))
    storage.calls = Counter()
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    generations = SPEC["ga"]["generations"]
    jobs = generations * -(-SPEC["ga"]["population_size"] // batch_size)
    # No looks on a timer: only results that complete a generation make the coordinator look;
    # and storage upkeep once, at the first result that leaves a generation waiting. No job
    # outlives its deadline either, however loaded the machine (a passed one means a look).
    config = CoordinatorConfig(
        batch_size=batch_size,
        check_interval_s=3600,
        upkeep_interval_s=3600,
        task_timeout_s=3600,
        write_behind_s=write_behind_s,
    )
    with LocalExecutor(1) as executor:
        storage.counting = True
        coordinator = Coordinator(storage, executor, config)
        final = coordinator.run_until_done(experiment.id, 120)
        coordinator.release_all()  # waits for the upkeep thread
        storage.counting = False
    assert final.status == ExperimentStatus.COMPLETED
    calls = storage.calls
    # The result that completes a generation is stored in its boundary's transaction, which
    # completes the generation and starts the next with its jobs dispatched; every other
    # result is held back to be written there too (write_behind_s), or, with holding off, in
    # a write of its own. Generation 0 starts on its own; the last completes alone, its
    # results written as they come (the held ones with the last).
    jobs_per_generation = jobs // generations
    if write_behind_s:
        assert calls["record_results"] == jobs_per_generation
    else:
        assert calls["record_results"] == jobs - (generations - 1)
    assert calls["start_generation"] == 1
    assert calls["mark_jobs_dispatched"] == 1
    assert calls["pending_or_expired_tasks"] == 1
    assert calls["complete_and_start_generation"] == generations - 1
    assert calls["complete_generation"] == 1
    # What the coordinator stored itself is not read back: the chromosomes of generation 0
    # once (it dispatches them from storage), no fitness at all.
    assert calls["get_chromosomes"] == 1
    assert calls["get_fitness"] == 0
    assert calls["get_individuals"] == 0  # no record per individual
    # The first look, the last generation's (the run stops there) and the end: none at a
    # boundary, where the boundary's transaction itself refuses a paused or cancelled run.
    assert calls["get_experiment"] <= 3
    assert calls["get_generation"] <= 1  # only on first sight
    assert calls["checkpoint"] == 2  # upkeep once; the truncation when the run completed
    assert_same_run(stored_run(storage, experiment.id), reference_run())


class OneResultPerPoll(InProcessExecutor):
    """An executor that runs each job in this process when it is submitted and delivers its
    results one per poll."""

    def submit(self, job: EvaluationJob) -> None:
        self.outbox.append(run_job(job.to_json_dict(), "test:1"))

    def poll(self, timeout_s: float) -> list[object]:
        delivered, self.outbox = self.outbox[:1], self.outbox[1:]
        return delivered


def test_a_pause_before_a_generations_last_result_keeps_its_boundary_from_starting_the_next(
    tmp_path: Any,
) -> None:
    storage = SqlStorage.from_url(migrated_sqlite(tmp_path))
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(
        batch_size=4, check_interval_s=3600, lease_ttl_s=3600, write_behind_s=3600
    )
    coordinator = Coordinator(storage, OneResultPerPoll(), config)
    assert coordinator.step(only=experiment.id)  # generation 0 out, its first result held
    assert storage.get_generation(experiment.id, 0).evaluations == 0  # for the boundary

    storage.set_status(experiment.id, ExperimentStatus.PAUSED)  # through the API, say
    while coordinator.step(only=experiment.id):
        pass

    # The results are stored (the held one first), but the boundary's transaction, refused,
    # did not start generation 1.
    assert storage.get_generation(experiment.id, 0).evaluations == 8
    paused = storage.get_experiment(experiment.id)
    assert (paused.status, paused.current_generation) == (ExperimentStatus.PAUSED, 0)
    storage.set_status(experiment.id, ExperimentStatus.RUNNING)
    final = coordinator.run_until_done(experiment.id, 120)
    assert final.status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment.id), reference_run())


class DisagreeingDuplicates(InProcessExecutor):
    """An executor that runs each job in this process and delivers every batch 0 twice: first
    with each copy's fitness halved (a worker that lies plausibly), then as computed."""

    def submit(self, job: EvaluationJob) -> None:
        honest = run_job(job.to_json_dict(), "honest:1")
        if job.batch == 0:
            listed = list_form(honest)  # the lie, one individual at a time
            lied = [
                {
                    **r,
                    "copy_fitness": [c / 2 for c in r["copy_fitness"]],
                    "fitness": math.fsum(c / 2 for c in r["copy_fitness"]),
                }
                for r in listed["results"]
            ]
            self.outbox.append({**listed, "worker": "liar:1", "results": lied})
        self.outbox.append(honest)


def test_the_ga_is_told_the_fitness_storage_kept_when_duplicates_disagree(tmp_path: Any) -> None:
    storage = SqlStorage.from_url(migrated_sqlite(tmp_path))
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])

    final = Coordinator(storage, DisagreeingDuplicates()).run_until_done(experiment.id, 120)

    assert final.status == ExperimentStatus.COMPLETED
    # The first copy to arrive is stored (the halved one); the coordinator must not tell the
    # GA the later copy it saw: every stored generation follows from the stored one before.
    spec = ExperimentSpec.model_validate(SPEC)
    state = initial_state(spec.ga, genome_layout(spec.organiser).n_genes, spec.seed)
    run = stored_run(storage, experiment.id)
    assert len(run) == SPEC["ga"]["generations"]
    for g, (chromosomes, fitness) in enumerate(run):
        assert chromosomes.tobytes() == ask(spec.ga, state).tobytes(), f"generation {g}"
        assert {i.worker for i in storage.get_individuals(experiment.id, g)} == {
            "liar:1",
            "honest:1",
        }
        state = tell(spec.ga, state, chromosomes, fitness)
    reference = reference_run()
    assert run[0][1].tobytes() != reference[0][1].tobytes()  # the lie was stored, and used


class NeverAnswers(InProcessExecutor):
    """An executor whose jobs stay out (their workers alive, no result yet); it counts how
    often the coordinator asks which jobs are lost."""

    def __init__(self) -> None:
        super().__init__()
        self.lost_asked = 0

    def submit(self, job: EvaluationJob) -> None:
        pass

    def lost(self, job_ids: Sequence[str]) -> list[str]:
        self.lost_asked += 1
        return []


def _checking_coordinator(
    tmp_path: Any,
    monkeypatch: pytest.MonkeyPatch,
    executor: NeverAnswers,
    task_timeout_s: float,
    storage_look_every: int,
) -> tuple[list[float], CountingStorage, str, Coordinator]:
    """A coordinator of one experiment on a counting storage, checking every 0.25 s of a
    monotonic clock the test moves (``clock[0]``), leases that never expire, and generation
    0 dispatched by its first look: (clock, storage, experiment id, coordinator)."""
    clock = [1000.0]
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])
    storage = CountingStorage.from_url(migrated_sqlite(tmp_path))
    storage.calls = Counter()
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(
        batch_size=4,
        task_timeout_s=task_timeout_s,
        lease_ttl_s=3600,
        check_interval_s=0.25,
        storage_look_every=storage_look_every,
        poll_interval_s=0.0,
    )
    coordinator = Coordinator(storage, executor, config)
    assert coordinator.step(only=experiment.id)  # first look: generation 0 dispatched
    return clock, storage, experiment.id, coordinator


def test_between_storage_looks_a_check_only_asks_for_lost_jobs_and_a_pause_is_seen_at_the_next(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    executor = NeverAnswers()
    clock, storage, experiment_id, coordinator = _checking_coordinator(
        tmp_path, monkeypatch, executor, task_timeout_s=3600, storage_look_every=4
    )
    asked = executor.lost_asked
    storage.counting = True
    for _ in range(8):  # 2 s of checks, 0.25 s apart: no deadline passes, nothing arrives
        clock[0] += 0.25
        assert coordinator.step(only=experiment_id)
    storage.counting = False
    # Every check asks which jobs are lost (their workers gone); only every 4th reads storage.
    assert executor.lost_asked - asked == 8
    assert storage.calls["get_experiment"] == 2
    assert storage.calls["get_generation"] == 2
    assert storage.calls["pending_or_expired_tasks"] == 2
    # A pause made through the API is seen at the next storage look (1 s here), not later.
    storage.set_status(experiment_id, ExperimentStatus.PAUSED)
    checks = 0
    while coordinator.step(only=experiment_id):
        clock[0] += 0.25
        checks += 1
        assert checks <= 4
    assert storage.get_experiment(experiment_id).status == ExperimentStatus.PAUSED


def test_a_held_deadline_that_passes_makes_the_next_check_read_storage_and_resend(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    clock, storage, experiment_id, coordinator = _checking_coordinator(
        tmp_path, monkeypatch, NeverAnswers(), task_timeout_s=0.1, storage_look_every=1000
    )
    storage.counting = True
    real_sleep(0.2)  # the deadlines in storage (wall clock) pass too
    clock[0] += 0.25
    coordinator.step(only=experiment_id)
    storage.counting = False
    assert storage.calls["pending_or_expired_tasks"] == 1
    assert storage.calls["mark_jobs_dispatched"] == 1  # the overdue batches went out again


class Silent(InProcessExecutor):
    """An executor that takes jobs and never answers; it records when each poll began and
    how long it was allowed to wait."""

    def __init__(self) -> None:
        super().__init__()
        self.waits: list[tuple[float, float]] = []

    def submit(self, job: EvaluationJob) -> None:
        pass

    def poll(self, timeout_s: float) -> list[object]:
        self.waits.append((time.monotonic(), timeout_s))
        return []


@pytest.mark.parametrize("only", [True, False])
def test_a_step_waits_for_results_until_its_next_look_falls_due_not_one_poll_interval(
    tmp_path: Any, only: bool
) -> None:
    storage = SqlStorage.from_url(migrated_sqlite(tmp_path))
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(poll_interval_s=0.05, check_interval_s=30, lease_ttl_s=3600)
    executor = Silent()
    coordinator = Coordinator(storage, executor, config)
    for _ in range(3):  # dispatches generation 0, then waits on it
        assert coordinator.step(only=experiment.id if only else None)
    # Each wait lasts until the experiment's next look (scanning: also the next scan, due
    # at the same time here), which an arriving result would cut short; not one poll.
    due = coordinator._active[experiment.id].next_check
    assert len(executor.waits) == 3
    for began, wait in executor.waits:
        assert wait > 1.0
        assert began + wait == pytest.approx(due, abs=0.05)


def test_a_step_waits_for_results_no_longer_than_until_the_next_scan_for_new_work(
    tmp_path: Any,
) -> None:
    storage = SqlStorage.from_url(migrated_sqlite(tmp_path))
    config = CoordinatorConfig(poll_interval_s=0.05, check_interval_s=30, lease_ttl_s=3600)
    executor = Silent()
    coordinator = Coordinator(storage, executor, config)
    assert not coordinator.step()  # scans: nothing to do; the next scan is due in 30 s
    real_sleep(0.5)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    assert coordinator.step(only=experiment.id)  # dispatched: its next look in 30 s from now
    assert coordinator.step()
    # A new experiment submitted meanwhile is found at the next scan: the wait ends there,
    # half a second before the held experiment's next look.
    began, wait = executor.waits[-1]
    assert began + wait == pytest.approx(coordinator._next_scan, abs=0.05)
    assert began + wait < coordinator._active[experiment.id].next_check - 0.3


class AnswersAtOnce(InProcessExecutor):
    """Runs each job in this process when it is submitted; its results come at the next poll."""

    def submit(self, job: EvaluationJob) -> None:
        self.outbox.append(run_job(job.to_json_dict(), "test:1"))


def test_the_lease_is_renewed_while_every_generation_ends_before_a_check_is_due(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    clock = [1000.0]
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])
    storage = CountingStorage.from_url(migrated_sqlite(tmp_path))
    storage.calls = Counter()
    spec = {**SPEC, "ga": {**SPEC["ga"], "generations": 40}}
    experiment = storage.create_experiment(spec, spec["seed"], spec["name"])
    config = CoordinatorConfig(
        batch_size=4, lease_ttl_s=3.0, check_interval_s=0.25, poll_interval_s=0.0
    )
    coordinator = Coordinator(storage, AnswersAtOnce(), config)
    storage.counting = True
    for _ in range(30):  # a generation every 0.1 s: each boundary puts the next check off
        assert coordinator.step(only=experiment.id)
        clock[0] += 0.1
    storage.counting = False
    assert storage.get_generation(experiment.id, 29).status.value == "complete"
    # The first look takes the lease for 3 s; it is extended every 1 s (a third of it) while
    # the run goes on, or another coordinator could take the experiment over mid-run.
    assert storage.calls["acquire_lease"] >= 3
    assert storage.calls["complete_and_start_generation"] >= 29
