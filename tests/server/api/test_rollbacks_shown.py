"""GET /experiments/{id} says when a run was rolled back, from which generation and why."""

from __future__ import annotations

from fastapi.testclient import TestClient

from core.spec import ExperimentSpec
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
