"""GET /metrics: the families Prometheus reads, parsed as Prometheus parses them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families
from prometheus_client.samples import Sample

from server.app import create_app
from server.settings import Settings
from server.storage import SqlStorage, migrate, sqlite_url_for
from server.storage.records import QUARANTINED_WORKER, VERIFICATION_FAILED
from tests.server.api.conftest import AUTH, TOKEN, Seeded, storage_of, submit

UNREACHABLE_REDIS = "redis://127.0.0.1:1/0"


def _scrape(client: TestClient) -> dict[str, list[Sample]]:
    response = client.get("/metrics")
    assert response.status_code == 200, response.text
    return {
        family.name: [*family.samples] for family in text_string_to_metric_families(response.text)
    }


def _types(client: TestClient) -> dict[str, str]:
    text = client.get("/metrics").text
    return {family.name: family.type for family in text_string_to_metric_families(text)}


def _value(samples: list[Sample], name: str, **labels: str) -> float:
    found = [s.value for s in samples if s.name == name and s.labels == labels]
    assert len(found) == 1, (name, labels, samples)
    return found[0]


def test_metrics_keep_the_service_families_with_their_values(
    client: TestClient, seeded: Seeded
) -> None:
    submit(client)
    storage_of(client).record_rejected(seeded.experiment_id, 0, 0, "wrong number of results")
    response = client.get("/metrics")
    assert response.headers["content-type"].startswith("text/plain; version=0.0.4")
    families = _scrape(client)
    experiments = families["umevo_experiments"]
    assert _value(experiments, "umevo_experiments", status="queued") == 2
    assert _value(experiments, "umevo_experiments", status="failed") == 0
    assert _value(families["umevo_evaluations"], "umevo_evaluations_total") == 4
    rate = _value(families["umevo_evaluations_per_second"], "umevo_evaluations_per_second")
    assert rate == pytest.approx(4 / 60, rel=1e-5)
    rejected = families["umevo_rejected_results"]
    assert _value(rejected, "umevo_rejected_results_total", reason="invalid") == 1
    assert _value(rejected, "umevo_rejected_results_total", reason="verification") == 0
    assert _value(families["umevo_quarantined_workers"], "umevo_quarantined_workers") == 0
    assert _value(families["umevo_queue_depth"], "umevo_queue_depth") == 0
    assert _value(families["umevo_live_workers"], "umevo_live_workers") == 2
    assert "umevo_redis_up" not in families  # only reported when Redis is configured


def test_refused_results_are_counted_by_reason_and_quarantined_workers_by_name(
    client: TestClient,
) -> None:
    experiment_id = submit(client)
    storage = storage_of(client)
    storage.start_generation(experiment_id, 0, seed=1, chromosomes=[[0.0]] * 3, batch_size=1)
    disproved = f"{VERIFICATION_FAILED}: individual 0: the result claims fitness=75.0"
    storage.record_rejected(experiment_id, 0, 0, disproved, worker="mallory:1")
    refused = f"{QUARANTINED_WORKER} 'mallory:1': its results are refused"
    storage.record_rejected(experiment_id, 0, 1, refused, worker="mallory:1")
    storage.record_rejected(experiment_id, 0, 2, "fitness is NaN", worker="evil")
    storage.quarantine_worker(experiment_id, "mallory:1", 0, 0, disproved)

    families = _scrape(client)

    rejected = families["umevo_rejected_results"]
    assert _value(rejected, "umevo_rejected_results_total", reason="verification") == 1
    assert _value(rejected, "umevo_rejected_results_total", reason="quarantined") == 1
    assert _value(rejected, "umevo_rejected_results_total", reason="invalid") == 1
    assert _value(families["umevo_quarantined_workers"], "umevo_quarantined_workers") == 1


def test_metrics_declare_counters_gauges_and_histograms(client: TestClient) -> None:
    client.get("/health")
    types = _types(client)
    assert types["umevo_experiments"] == "gauge"
    assert types["umevo_evaluations"] == "counter"
    assert types["umevo_evaluations_per_second"] == "gauge"
    assert types["umevo_rejected_results"] == "counter"
    assert types["umevo_quarantined_workers"] == "gauge"
    assert types["umevo_queue_depth"] == "gauge"
    assert types["umevo_live_workers"] == "gauge"
    assert types["umevo_http_requests"] == "counter"
    assert types["umevo_http_request_duration_seconds"] == "histogram"


def test_metrics_include_the_process_and_python_collectors(client: TestClient) -> None:
    families = _scrape(client)
    assert _value(families["process_resident_memory_bytes"], "process_resident_memory_bytes") > 0
    assert _value(families["process_cpu_seconds"], "process_cpu_seconds_total") > 0
    assert "python_info" in families
    assert "python_gc_collections" in families


def _requests(families: dict[str, list[Sample]], name: str, **labels: str) -> float:
    """The request series with these labels; 0 before its first request."""
    found = [
        s.value
        for s in families["umevo_http_requests"] + families["umevo_http_request_duration_seconds"]
        if s.name == name and s.labels == labels
    ]
    return found[0] if found else 0.0


def test_request_counter_of_a_route_grows_with_each_request(
    client: TestClient, seeded: Seeded
) -> None:
    labels = {"method": "GET", "route": "/experiments/{experiment_id}", "status": "200"}
    before = _scrape(client)
    for _ in range(2):
        assert client.get(f"/experiments/{seeded.experiment_id}").status_code == 200
    after = _scrape(client)
    for name in ["umevo_http_requests_total", "umevo_http_request_duration_seconds_count"]:
        assert _requests(after, name, **labels) == _requests(before, name, **labels) + 2, name
    bucket = "umevo_http_request_duration_seconds_bucket"
    inf = labels | {"le": "+Inf"}
    assert _requests(after, bucket, **inf) == _requests(before, bucket, **inf) + 2
    assert _requests(after, "umevo_http_request_duration_seconds_sum", **labels) > 0


def test_request_labels_use_the_route_template_not_the_raw_path(
    client: TestClient, seeded: Seeded
) -> None:
    client.get(f"/experiments/{seeded.experiment_id}/generations")
    client.get("/experiments/exp-000000000000")  # unknown id: still one template
    client.get("/no/such/path")
    assert client.get("/dashboard/app.js").status_code == 200
    client.post("/experiments", content=b"x" * 2_000_000, headers=AUTH)  # 413 before routing
    samples = _scrape(client)["umevo_http_requests"]
    seen = {
        (s.labels["method"], s.labels["route"], s.labels["status"])
        for s in samples
        if s.name == "umevo_http_requests_total"
    }
    assert ("GET", "/experiments/{experiment_id}/generations", "200") in seen
    assert ("GET", "/experiments/{experiment_id}", "404") in seen
    assert ("GET", "unmatched", "404") in seen
    assert ("POST", "/experiments", "413") in seen
    assert ("GET", "/dashboard/{path}", "200") in seen
    assert not any(seeded.experiment_id in route for _, route, _ in seen)


def test_each_app_counts_only_its_own_requests(make_client: Callable[..., TestClient]) -> None:
    first, second = make_client(), make_client()
    for _ in range(3):
        first.get("/health")
    labels = {"method": "GET", "route": "/health", "status": "200"}
    assert _value(_scrape(first)["umevo_http_requests"], "umevo_http_requests_total", **labels) == 3
    assert not [
        s for s in _scrape(second)["umevo_http_requests"] if s.labels.get("route") == "/health"
    ]


def test_unreachable_redis_reads_as_redis_down(make_client: Callable[..., TestClient]) -> None:
    families = _scrape(make_client(redis_url=UNREACHABLE_REDIS))
    assert _value(families["umevo_redis_up"], "umevo_redis_up") == 0
    assert _value(families["umevo_live_workers"], "umevo_live_workers") == 0
    assert _value(families["umevo_queue_depth"], "umevo_queue_depth") == 0


def test_an_unexpected_error_is_counted_as_a_500_of_its_route(tmp_path: Path) -> None:
    url = sqlite_url_for(tmp_path)
    migrate.upgrade(url)

    class Broken(SqlStorage):
        def get_experiment(self, experiment_id: str) -> Any:
            raise RuntimeError("storage broke")

    settings = Settings(data_dir=tmp_path, api_token=TOKEN)
    app = create_app(settings, storage=Broken.from_url(url))
    with TestClient(app, raise_server_exceptions=False) as client:
        assert client.get("/experiments/exp-000000000000").status_code == 500
        families = _scrape(client)
    labels = {"method": "GET", "route": "/experiments/{experiment_id}", "status": "500"}
    assert _requests(families, "umevo_http_requests_total", **labels) == 1


def test_a_made_up_http_method_is_counted_as_other_not_a_new_series(client: TestClient) -> None:
    # The method label took whatever token a client sent: every made-up method (a scanner's
    # or a fuzzer's) was a new time series, as raw paths would be.
    for made_up in ("FOO1", "FOO2", "PROPFIND"):
        client.request(made_up, "/experiments")
    client.request("PATCH", "/experiments")
    samples = _scrape(client)["umevo_http_requests"]
    methods = {s.labels["method"] for s in samples if s.name == "umevo_http_requests_total"}
    assert not methods & {"FOO1", "FOO2", "PROPFIND"}
    assert {"other", "PATCH"} <= methods
