"""Submitting, reading, listing and steering experiments."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.server.api.conftest import AUTH, submit, tiny_spec


def test_submitted_spec_reads_back_queued_and_listed(client: TestClient) -> None:
    response = client.post("/experiments", json=tiny_spec(), headers=AUTH)
    assert response.status_code == 201
    created = response.json()
    assert created["status"] == "queued"
    assert created["owner"] == "default"
    assert response.headers["location"] == f"/experiments/{created['id']}"

    got = client.get(f"/experiments/{created['id']}").json()
    assert got["spec"]["ga"]["population_size"] == 4
    assert got["spec"]["organiser"]["zero_utility"] == "B3.1"  # stored resolved, not "auto"
    assert (got["name"], got["seed"]) == ("tiny", 3)
    assert (got["progress"], got["current_generation"], got["generations"]) == (0.0, 0, 5)
    assert got["best"] is None and got["rejected_results"] == 0
    assert got["timings"]["started_at"] is None

    listed = client.get("/experiments").json()
    assert listed["total"] == 1
    assert [item["id"] for item in listed["items"]] == [created["id"]]


def test_list_filters_by_status_and_pages(client: TestClient) -> None:
    ids = [submit(client) for _ in range(3)]
    assert client.post(f"/experiments/{ids[0]}/cancel", headers=AUTH).status_code == 200

    cancelled = client.get("/experiments", params={"status": "cancelled"}).json()
    assert [item["id"] for item in cancelled["items"]] == [ids[0]]
    queued = client.get("/experiments", params={"status": "queued"}).json()
    assert queued["total"] == 2

    page = client.get("/experiments", params={"limit": 2, "offset": 2}).json()
    assert (page["total"], len(page["items"]), page["offset"]) == (3, 1, 2)


def test_list_limit_is_bounded(client: TestClient) -> None:
    response = client.get("/experiments", params={"limit": 201})
    assert response.status_code == 422
    item = response.json()["detail"][0]
    assert item["field"] == "limit"
    assert "201" in item["message"] and "200" in item["message"]


def test_unknown_status_filter_names_the_choices(client: TestClient) -> None:
    response = client.get("/experiments", params={"status": "sleeping"})
    assert response.status_code == 422
    assert "queued" in response.json()["detail"][0]["fix"]


def test_idempotency_key_returns_the_same_experiment(client: TestClient) -> None:
    key = {"Idempotency-Key": "run-42"}
    first = submit(client, headers={**AUTH, **key})
    second = submit(client, headers={**AUTH, **key})
    assert first == second
    assert client.get("/experiments").json()["total"] == 1
    assert submit(client, headers={**AUTH, "Idempotency-Key": "run-43"}) != first


def test_idempotency_key_reused_for_another_spec_conflicts(client: TestClient) -> None:
    key = {"Idempotency-Key": "run-42"}
    submit(client, headers={**AUTH, **key})
    response = client.post("/experiments", json=tiny_spec(seed=4), headers={**AUTH, **key})
    assert response.status_code == 409
    item = response.json()["detail"][0]
    assert item["field"] == "Idempotency-Key" and "new Idempotency-Key" in item["fix"]


def test_pause_resume_cancel_and_no_resume_after_cancel(client: TestClient) -> None:
    experiment_id = submit(client)

    def act(action: str) -> tuple[int, dict[str, Any]]:
        response = client.post(f"/experiments/{experiment_id}/{action}", headers=AUTH)
        return response.status_code, response.json()

    assert act("pause")[1]["status"] == "paused"
    assert act("resume")[1]["status"] == "running"
    assert act("pause")[1]["status"] == "paused"
    cancelled = act("cancel")[1]
    assert cancelled["status"] == "cancelled"
    assert cancelled["timings"]["finished_at"] is not None

    status, body = act("resume")
    assert status == 409
    assert body["code"] == "invalid_transition"
    item = body["detail"][0]
    assert "cancelled" in item["message"] and "running" in item["message"]
    assert "create a new experiment" in item["fix"]


def test_resume_of_a_queued_experiment_leaves_it_queued(client: TestClient) -> None:
    experiment_id = submit(client)
    response = client.post(f"/experiments/{experiment_id}/resume", headers=AUTH)
    assert response.json()["status"] == "queued"


def test_unknown_experiment_is_404_with_a_hint(client: TestClient) -> None:
    for path in [
        "/experiments/exp-missing",
        "/experiments/exp-missing/generations",
        "/experiments/exp-missing/best",
        "/experiments/exp-missing/replay",
    ]:
        response = client.get(path)
        assert response.status_code == 404, path
        body = response.json()
        assert body["code"] == "not_found"
        assert "exp-missing" in body["detail"][0]["message"]
        assert "GET /experiments" in body["detail"][0]["fix"]
    response = client.post("/experiments/exp-missing/cancel", headers=AUTH)
    assert response.status_code == 404


def test_unknown_route_is_404_in_the_same_shape(client: TestClient) -> None:
    response = client.get("/nothing-here")
    assert response.status_code == 404
    assert response.json()["detail"][0]["fix"].startswith("see /docs")
