"""Every refused worker result is counted, per reason and per worker name, in
``GET /experiments/{id}`` and ``/metrics``: twenty disproved forgeries of one batch under
twenty names are twenty (the old key, one row per dispatch attempt, kept one of them)."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from server.app import create_app
from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.messages import EvaluationJob
from server.settings import Settings
from server.storage import ExperimentStatus, SqlStorage, migrate
from tests.server.coordinator.test_verify import SPEC, Flooder


class TwentySybils(Flooder):
    """Twenty forgeries of generation 0's batch 0 under twenty fresh names, once."""

    forgeries = 20
    sent = False

    def submit(self, job: EvaluationJob) -> None:
        if self.sent:
            self.forgeries = 0
        self.sent = self.sent or (job.generation, job.batch) == (0, 0)
        super().submit(job)


def test_twenty_disproved_results_under_twenty_names_are_twenty_in_the_api_and_metrics(
    tmp_path: Path,
) -> None:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    experiment = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"])
    config = CoordinatorConfig(batch_size=3, verify_results=True)
    final = Coordinator(storage, TwentySybils(), config).run_until_done(experiment.id, 120)
    assert final.status == ExperimentStatus.COMPLETED

    app = create_app(Settings(data_dir=tmp_path, api_token="t"), storage=storage)
    with TestClient(app) as client:
        got = client.get(f"/experiments/{experiment.id}").json()
        metrics = client.get("/metrics").text

    assert got["rejected_results"] == 20
    assert got["rejected_by_reason"] == {"verification": 20, "quarantined": 0, "invalid": 0}
    assert got["rejected_workers"] == 20
    named = got["rejected_by_worker"]
    assert len(named) == 20
    assert sorted(w["worker"] for w in named) == sorted(f"sybil-{k}:1" for k in range(20))
    assert all(w["total"] == 1 and w["by_reason"] == {"verification": 1} for w in named)
    samples = {
        s.labels["reason"]: s.value
        for family in text_string_to_metric_families(metrics)
        if family.name == "umevo_rejected_results"
        for s in family.samples
        if s.name == "umevo_rejected_results_total"
    }
    assert samples == {"verification": 20.0, "quarantined": 0.0, "invalid": 0.0}


def test_the_per_worker_breakdown_names_the_twenty_most_refused_and_counts_every_name(
    tmp_path: Path,
) -> None:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    exp = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"]).id
    storage.start_generation(exp, 0, seed=1, chromosomes=[[0.0] * 4] * 3, batch_size=3)
    for k in range(30):  # thirty names, one refusal each ...
        storage.record_rejected(exp, 0, 0, "verification failed: x", worker=f"w{k:02d}")
    for _ in range(3):  # ... and one of them refused three more times, quarantined
        storage.record_rejected(exp, 0, 0, "quarantined worker 'w29'", worker="w29")

    app = create_app(Settings(data_dir=tmp_path, api_token="t"), storage=storage)
    with TestClient(app) as client:
        got = client.get(f"/experiments/{exp}").json()

    assert got["rejected_results"] == 33
    assert got["rejected_by_reason"] == {"verification": 30, "quarantined": 3, "invalid": 0}
    assert got["rejected_workers"] == 30
    named = got["rejected_by_worker"]
    assert len(named) == 20  # bounded: names are the forger's to choose
    assert named[0] == {
        "worker": "w29",
        "total": 4,
        "by_reason": {"quarantined": 3, "verification": 1},
    }
    assert [w["worker"] for w in named[1:]] == [f"w{k:02d}" for k in range(19)]


def test_refusals_past_the_storage_caps_are_still_counted_in_the_api_and_metrics(
    tmp_path: Path,
) -> None:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    storage = SqlStorage.from_url(url)
    storage.rejected_rows_per_experiment, storage.rejected_rows_per_worker = 8, 3
    exp = storage.create_experiment(SPEC, SPEC["seed"], SPEC["name"]).id
    storage.start_generation(exp, 0, seed=1, chromosomes=[[0.0] * 4] * 3, batch_size=3)
    for _ in range(10):  # one name's flood: 3 rows, 7 counted past its cap
        storage.record_rejected(exp, 0, 0, "quarantined worker 'm'", worker="m")
    for k in range(20):  # fresh names: 5 rows, then past the experiment's cap
        storage.record_rejected(exp, 0, 0, "verification failed: x", worker=f"s{k:02d}")

    app = create_app(Settings(data_dir=tmp_path, api_token="t"), storage=storage)
    with TestClient(app) as client:
        got = client.get(f"/experiments/{exp}").json()
        metrics = client.get("/metrics").text

    assert got["rejected_results"] == 30 and got["rejected_unstored"] == 22
    assert got["rejected_by_reason"] == {"verification": 20, "quarantined": 10, "invalid": 0}
    assert got["rejected_workers"] == 6  # m and the five fresh names stored as rows
    assert got["rejected_by_worker"][0] == {
        "worker": None,
        "total": 15,
        "by_reason": {"verification": 15},
    }
    assert got["rejected_by_worker"][1]["worker"] == "m"
    assert got["rejected_by_worker"][1]["total"] == 10
    samples = {
        s.labels["reason"]: s.value
        for family in text_string_to_metric_families(metrics)
        for s in family.samples
        if s.name == "umevo_rejected_results_total"
    }
    assert samples == {"verification": 20.0, "quarantined": 10.0, "invalid": 0.0}
