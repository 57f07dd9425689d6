"""`LocalExecutor` (inline and with a process pool) returns what a direct `evaluate` returns."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from core.evaluation.evaluate import evaluate, trajectory
from core.spec import ExperimentSpec
from server.execution import LocalExecutor, RQExecutor, make_executor
from server.execution.errors import InvalidResult
from server.execution.messages import BatchResult, EvaluationJob
from server.execution.validate import validate_result
from tests.services import REDIS_URL
from tests.worker.support import (
    GENERATION_SEED,
    assert_bit_identical,
    chromosomes,
    make_job,
    tiny_spec,
)


def split_jobs(spec: ExperimentSpec, rows: np.ndarray, sizes: list[int]) -> list[EvaluationJob]:
    jobs, start = [], 0
    for batch, size in enumerate(sizes):
        jobs.append(make_job(spec, rows[start : start + size], batch=batch, first_index=start))
        start += size
    return jobs


def collect(executor: LocalExecutor, jobs: list[EvaluationJob]) -> list[BatchResult]:
    by_id = {job.job_id(): job for job in jobs}
    results: list[BatchResult] = []
    deadline = time.monotonic() + 60
    while len(results) < len(jobs) and time.monotonic() < deadline:
        for raw in executor.poll(timeout_s=5.0):
            assert isinstance(raw, dict)
            job_id = f"umevo-{raw['experiment_id']}-g0-b{raw['batch']}-a1"
            results.append(validate_result(by_id[job_id], raw))
    assert len(results) == len(jobs), "not every batch came back"
    return sorted(results, key=lambda r: r.first_index)


@pytest.mark.parametrize("processes", [1, 2])
def test_local_executor_matches_direct_evaluate(processes: int) -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 7)
    direct = evaluate(spec, rows, GENERATION_SEED)
    assert direct.fitness.any()
    jobs = split_jobs(spec, rows, [3, 3, 1])
    with LocalExecutor(processes) as executor:
        for job in jobs:
            executor.submit(job)
        assert executor.queue_depth() >= 1
        results = collect(executor, jobs)
        assert executor.queue_depth() == 0
    assert_bit_identical(results, direct)


@pytest.mark.parametrize("processes", [1, 2])
def test_resubmitting_a_pending_job_is_a_no_op(processes: int) -> None:
    spec = tiny_spec()
    job = make_job(spec, chromosomes(spec, 2))
    with LocalExecutor(processes) as executor:
        executor.submit(job)
        executor.submit(job)
        arrived: list[object] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (executor.queue_depth() or not arrived):
            arrived += executor.poll(timeout_s=5.0)
        assert len(arrived) == 1


def test_a_failing_batch_comes_back_as_a_failure_the_validator_refuses() -> None:
    spec = tiny_spec()
    wrong_length = make_job(spec, np.zeros((2, 3)))  # the organiser needs hundreds of genes
    with LocalExecutor(1) as executor:
        executor.submit(wrong_length)
        (raw,) = executor.poll(timeout_s=1.0)
    with pytest.raises(InvalidResult, match="could not evaluate the batch: ValueError"):
        validate_result(wrong_length, raw)


@pytest.mark.parametrize("processes", [0, 2])
def test_poll_with_nothing_in_flight_returns_at_once(processes: int) -> None:
    with LocalExecutor(processes) as executor:
        started = time.monotonic()
        assert executor.poll(timeout_s=10.0) == []
        assert time.monotonic() - started < 1.0


def test_closed_executor_refuses_work() -> None:
    executor = LocalExecutor(1)
    executor.close()
    spec = tiny_spec()
    with pytest.raises(RuntimeError, match="closed"):
        executor.submit(make_job(spec, chromosomes(spec, 1)))


def test_make_executor_picks_by_redis_url() -> None:
    local = make_executor(None, 1)
    assert isinstance(local, LocalExecutor)
    local.close()
    remote = make_executor(REDIS_URL, 4)  # connects lazily
    assert isinstance(remote, RQExecutor)
    remote.close()


def _pid(result: BatchResult) -> int:
    return int(result.worker.rsplit(":", 1)[1])  # a result names its process hostname:pid


def test_the_pool_processes_run_at_the_configured_niceness_and_return_the_same_results() -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 6)
    jobs = split_jobs(spec, rows, [2, 2, 2])
    own = os.getpriority(os.PRIO_PROCESS, 0)
    outcomes = {}
    for nice in (0, 10):
        with LocalExecutor(2, nice=nice) as executor:
            for job in jobs:
                executor.submit(job)
            results = collect(executor, jobs)
            # The pool's processes are alive until the executor closes.
            priorities = {os.getpriority(os.PRIO_PROCESS, _pid(r)) for r in results}
        assert priorities == {min(own + nice, 19)}
        outcomes[nice] = results
    assert_bit_identical(outcomes[10], evaluate(spec, rows, GENERATION_SEED))
    timings = {"worker", "elapsed_s", "evaluation_cpu_s"}
    assert [r.model_dump(exclude=timings) for r in outcomes[10]] == [
        r.model_dump(exclude=timings) for r in outcomes[0]
    ]


def test_a_niceness_outside_0_to_19_is_refused_with_the_bounds() -> None:
    with pytest.raises(ValueError, match=r"nice=20 is outside 0\.\.19"):
        LocalExecutor(2, nice=20)


def test_make_executor_passes_the_niceness_to_the_local_pool() -> None:
    local = make_executor(None, 2, nice=7)
    assert isinstance(local, LocalExecutor) and local.nice == 7
    local.close()


def _unusable_trajectory(spec: ExperimentSpec, generation_seed: int) -> np.ndarray:
    poses = np.array(trajectory(spec, generation_seed))
    poses[-1, 0, 0] = np.nan  # provide_trajectory refuses it where it arrives
    return poses


def test_a_split_generation_carries_the_trajectory_computed_here_to_the_pool_processes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spec = tiny_spec()
    rows = chromosomes(spec, 4)
    jobs = split_jobs(spec, rows, [2, 2])  # jobs of 2 in a generation of 100: about 50 jobs
    monkeypatch.setattr("server.execution.local.trajectory", _unusable_trajectory)
    with LocalExecutor(2) as executor:
        for job in jobs:
            executor.submit(job)
        raws: list[object] = []
        deadline = time.monotonic() + 60
        while len(raws) < len(jobs) and time.monotonic() < deadline:
            raws += executor.poll(timeout_s=5.0)
    assert len(raws) == len(jobs), "not every batch came back"
    # Each process used the array this process computed (and refused it), not its own.
    for raw in raws:
        assert isinstance(raw, dict) and "not finite" in raw["error"]


def test_a_generation_in_two_jobs_computes_its_trajectory_in_each_pool_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spec = ExperimentSpec.model_validate(
        {"evaluation": {"copies": 2, "steps": 100}, "ga": {"population_size": 4}}
    )
    rows = chromosomes(spec, 4)
    jobs = split_jobs(spec, rows, [2, 2])  # carrying would save nothing here
    monkeypatch.setattr("server.execution.local.trajectory", _unusable_trajectory)
    with LocalExecutor(2) as executor:
        for job in jobs:
            executor.submit(job)
        results = collect(executor, jobs)
    assert_bit_identical(results, evaluate(spec, rows, GENERATION_SEED))
