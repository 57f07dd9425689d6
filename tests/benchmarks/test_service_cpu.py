"""The service-CPU account shared by `service_overhead.py` and `study_throughput.py`
(`benchmarks/service_cpu.py`) computes what it says (no timing is judged)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from benchmarks.service_cpu import EvaluationClock, StorageClock, service_share
from server.execution.rq_executor import RQExecutor
from server.storage import migrate, sqlite_url_for


def test_the_workers_part_is_their_cpu_beyond_what_their_evaluations_took() -> None:
    share = service_share(
        evaluation_cpu_s=2.0, coordinator_cpu_s=0.04, workers_cpu_s=2.06, redis_cpu_s=0.02
    )
    assert share["workers_beyond_evaluation_cpu_s"] == pytest.approx(0.06)
    assert share["coordinator_share"] == pytest.approx(0.02)
    assert share["workers_beyond_evaluation_share"] == pytest.approx(0.03)
    assert share["redis_share"] == pytest.approx(0.01)
    assert share["service_cpu_s"] == pytest.approx(0.04 + 0.06 + 0.02)
    assert share["service_share"] == pytest.approx(0.06)
    parts = ("coordinator", "workers_beyond_evaluation", "redis")
    assert math.fsum(share[f"{p}_share"] for p in parts) == pytest.approx(share["service_share"])


def test_a_share_of_no_evaluation_is_refused() -> None:
    with pytest.raises(ValueError, match=r"evaluation_cpu_s=0\.0 must be positive"):
        service_share(0.0, 0.1, 0.1, 0.1)


def test_the_evaluation_clock_adds_up_what_each_generations_results_report(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    delivered = [
        {"experiment_id": "a", "generation": 3, "evaluation_cpu_s": 0.25},
        {"experiment_id": "a", "generation": 3, "evaluation_cpu_s": 0.5},
        {"experiment_id": "b", "generation": 3, "evaluation_cpu_s": 1.0},
        {"experiment_id": "a", "generation": 4},  # a worker that does not report it
        b"not json",
    ]
    monkeypatch.setattr(RQExecutor, "poll", lambda self, timeout_s: list(delivered))
    clock = EvaluationClock("redis://127.0.0.1:1/0")  # never connects: poll is replaced
    assert clock.poll(0.1) == delivered  # passed on unchanged
    assert dict(clock.evaluation_cpu_s) == {("a", 3): 0.75, ("b", 3): 1.0}
    assert dict(clock.results) == {("a", 3): 2, ("b", 3): 1}


def test_the_storage_clock_counts_each_public_call_and_its_cpu(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path)
    migrate.upgrade(url)
    storage = StorageClock.from_url(url)
    experiment = storage.create_experiment({"name": "x"}, 1, "x")
    for _ in range(3):
        assert storage.get_experiment(experiment.id).id == experiment.id
    clock = storage.clock()
    assert clock["get_experiment"]["calls"] == 3 and clock["create_experiment"]["calls"] == 1
    assert all(row["cpu_s"] >= 0 for row in clock.values())
    storage.close()
