"""The dashboard's reads are kept between writes (server/api/read_cache.py), yet a write through
this server shows in the very next read (and scrape of /metrics), another process's write
within TTL_S.

The read cache runs on a clock the test moves (``hold_read_cache_clock``): an answer that is
served fresh here was rebuilt because of a write, never because time passed.
"""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from core.spec import ExperimentSpec
from server.api.metrics.collectors import ExperimentCollector
from server.api.read_cache import TTL_S
from server.storage import ExperimentStatus, SqlStorage
from tests.server.api.conftest import (
    AUTH,
    ReadClock,
    hold_read_cache_clock,
    seed_generation,
    storage_of,
    submit,
    tiny_spec,
)


def _status(client: TestClient, experiment_id: str) -> str:
    status: str = client.get(f"/experiments/{experiment_id}").json()["status"]
    return status


def _ids(client: TestClient, **params: Any) -> list[str]:
    page = client.get("/experiments", params={"limit": 20, **params}).json()
    return [item["id"] for item in page["items"]]


def _queued(client: TestClient) -> float:
    text = client.get("/metrics").text
    (family,) = [f for f in text_string_to_metric_families(text) if f.name == "umevo_experiments"]
    (queued,) = [s.value for s in family.samples if s.labels == {"status": "queued"}]
    return queued


def test_a_submission_shows_in_the_next_listing_and_metrics_at_once(client: TestClient) -> None:
    hold_read_cache_clock(client)
    assert _ids(client) == [] and _queued(client) == 0  # kept from now on
    experiment_id = submit(client)
    assert _ids(client) == [experiment_id]
    assert _queued(client) == 1


def test_pause_resume_and_cancel_show_in_the_next_reads_at_once(client: TestClient) -> None:
    hold_read_cache_clock(client)
    experiment_id = submit(client)
    assert _status(client, experiment_id) == "queued"
    for action, status in [
        ("pause", "paused"),
        ("resume", "running"),
        ("pause", "paused"),
        ("cancel", "cancelled"),
    ]:
        response = client.post(f"/experiments/{experiment_id}/{action}", headers=AUTH)
        assert response.status_code == 200, response.text
        assert _status(client, experiment_id) == status, action
        assert _ids(client, status=status) == [experiment_id], action


def test_the_coordinators_writes_through_the_same_storage_show_at_once(client: TestClient) -> None:
    hold_read_cache_clock(client)
    spec = tiny_spec()
    experiment_id = submit(client, spec)
    base = f"/experiments/{experiment_id}"
    assert client.get(f"{base}/generations").json()["total"] == 0
    assert client.get(f"{base}/best").status_code == 404
    assert client.get(base).json()["current_generation"] == 0
    assert client.get("/workers").json()["quarantined"] == []

    storage = storage_of(client)  # the embedded coordinator writes through the app's storage
    seeded = seed_generation(storage, experiment_id, ExperimentSpec.model_validate(spec))
    storage.quarantine_worker(experiment_id, "host:1", 0, 0, "did not survive re-evaluation")

    assert client.get(f"{base}/generations").json()["total"] == 1
    assert client.get(f"{base}/best").json()["index"] == seeded.best_index
    assert client.get(base).json()["current_generation"] == 1
    assert [q["worker"] for q in client.get("/workers").json()["quarantined"]] == ["host:1"]


def test_another_processs_write_shows_once_the_kept_answer_is_ttl_old(
    client: TestClient, other_process: SqlStorage
) -> None:
    clock = hold_read_cache_clock(client)
    experiment_id = submit(client)
    assert _status(client, experiment_id) == "queued"  # built at 0.0, kept until TTL_S
    assert _ids(client) == [experiment_id]

    other_process.set_status(experiment_id, ExperimentStatus.PAUSED)
    added = other_process.create_experiment(tiny_spec(), seed=1, name="elsewhere").id
    clock.now = TTL_S * 0.99
    assert _status(client, experiment_id) == "queued"  # kept: this server saw no write
    assert _ids(client) == [experiment_id]
    clock.now = TTL_S
    assert _status(client, experiment_id) == "paused"
    assert _ids(client) == [added, experiment_id]


def test_the_metrics_counts_show_this_processs_writes_at_once_and_others_within_ttl(
    client: TestClient, other_process: SqlStorage
) -> None:
    clock = ReadClock()
    storage = storage_of(client)
    collector = ExperimentCollector(lambda: storage, clock=clock)

    def queued() -> float:
        (family,) = [f for f in collector.collect() if f.name == "umevo_experiments"]
        (count,) = [s.value for s in family.samples if s.labels == {"status": "queued"}]
        return count

    assert queued() == 0
    submit(client)  # through this server's storage
    assert queued() == 1
    other_process.create_experiment(tiny_spec(), seed=1, name="elsewhere")
    clock.now = TTL_S * 0.99
    assert queued() == 1
    clock.now = TTL_S
    assert queued() == 2
