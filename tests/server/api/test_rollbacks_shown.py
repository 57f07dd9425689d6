"""GET /experiments/{id} says when a run was rolled back, from which generation and why."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from core.spec import ExperimentSpec
from server.storage import Conflict, ExperimentStatus
from tests.server.api.conftest import seed_generation, storage_of, submit, tiny_spec


def test_an_experiment_rolled_back_lists_the_rollback_with_its_generations_and_reason(
    client: TestClient,
) -> None:
    experiment_id = submit(client)
    storage = storage_of(client)
    seed_generation(storage, experiment_id, ExperimentSpec.model_validate(tiny_spec()))
    assert client.get(f"/experiments/{experiment_id}").json()["rollbacks"] == []

    storage.roll_back(
        experiment_id, 0, {}, None, "mallory", "worker identity 'mallory' was caught (a lie)"
    )

    got = client.get(f"/experiments/{experiment_id}").json()
    (rollback,) = got["rollbacks"]
    assert rollback["epoch"] == 1
    assert (rollback["from_generation"], rollback["reached_generation"]) == (0, 1)
    assert rollback["identity"] == "mallory"
    assert rollback["reason"] == "worker identity 'mallory' was caught (a lie)"
    assert got["current_generation"] == 0 and got["best"] is None
    assert client.get(f"/experiments/{experiment_id}/generations").json()["items"] == []


def test_a_reopened_completed_experiment_says_so_in_its_rollback(client: TestClient) -> None:
    experiment_id = submit(client)
    storage = storage_of(client)
    seed_generation(storage, experiment_id, ExperimentSpec.model_validate(tiny_spec()))
    storage.set_status(experiment_id, ExperimentStatus.RUNNING)
    storage.set_status(experiment_id, ExperimentStatus.COMPLETED)
    assert client.get(f"/experiments/{experiment_id}").json()["status"] == "completed"

    storage.roll_back(experiment_id, 0, {}, None, "mallory", "caught later", reopen=True)

    got = client.get(f"/experiments/{experiment_id}").json()
    (rollback,) = got["rollbacks"]
    assert rollback["reopened"] is True and rollback["from_generation"] == 0
    assert got["status"] == "queued" and got["timings"]["finished_at"] is None


def test_only_a_completed_experiment_is_reopened_by_a_rollback(client: TestClient) -> None:
    experiment_id = submit(client)
    storage = storage_of(client)
    with pytest.raises(Conflict, match="only a completed experiment is reopened"):
        storage.roll_back(experiment_id, 0, {}, None, "mallory", "caught", reopen=True)
    assert client.get(f"/experiments/{experiment_id}").json()["rollbacks"] == []
