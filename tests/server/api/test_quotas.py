"""A submission above UMEVO_CONFIRM_CORE_HOURS needs 'Confirm-Compute: yes' (428 naming the
header otherwise), and a user's token is held to its quotas of unfinished experiments
(UMEVO_QUOTA_EXPERIMENTS) and estimated core-hours in flight (UMEVO_QUOTA_CORE_HOURS): 429
naming the quota, the token's use and the setting, nothing stored. Over HTTP, real app."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.services.quotas import core_hours_left
from server.api.token import hash_token
from server.settings import Settings
from tests.server.api.conftest import AUTH, storage_of, submit, tiny_spec
from tests.serving import REPO

ALICE_TOKEN = "alice-quota-token"
ALICE = {"Authorization": f"Bearer {ALICE_TOKEN}"}
# tiny_spec is 4 x 5 x 2 x 50 = 2,000 robot-steps: 0.5 core-hours at this rate.
SLOW = {"robot_steps_per_core_s": 2000 / 1800}
CONFIRM = {"Confirm-Compute": "yes"}


@pytest.fixture
def lab(make_client: Callable[..., TestClient], tmp_path: Path) -> Callable[..., TestClient]:
    """An app with a user alice (tokens file) and the given settings."""
    path = tmp_path / "tokens"
    path.write_text(f"alice: {hash_token(ALICE_TOKEN)}\n")

    def make(**settings: Any) -> TestClient:
        return make_client(api_tokens_file=path, **SLOW, **settings)

    return make


def _error(response: Any, status: int) -> dict[str, Any]:
    assert response.status_code == status, response.text
    body: dict[str, Any] = response.json()
    return body


def test_a_submission_above_the_confirmation_threshold_is_428_naming_the_header_and_the_fix(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(confirm_core_hours=0.25)
    for headers in (AUTH, {**AUTH, "Confirm-Compute": "no"}):
        body = _error(client.post("/experiments", json=tiny_spec(), headers=headers), 428)
        assert body["code"] == "confirmation_required"
        (item,) = body["detail"]
        assert item["field"] == "Confirm-Compute"
        assert item["value"] == 0.5
        assert "UMEVO_CONFIRM_CORE_HOURS=0.25" in item["message"]
        assert "nothing was stored" in item["message"]
        assert "'Confirm-Compute: yes'" in item["fix"] and "umevo submit --yes" in item["fix"]
    assert client.get("/experiments").json()["total"] == 0
    confirmed = client.post("/experiments", json=tiny_spec(), headers={**AUTH, **CONFIRM})
    assert confirmed.status_code == 201, confirmed.text
    below = lab(confirm_core_hours=1.0)  # 0.5 core-hours: no confirmation needed
    assert below.post("/experiments", json=tiny_spec(), headers=AUTH).status_code == 201


def test_a_users_unfinished_experiments_are_held_to_the_quota_with_a_429_naming_it(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(quota_experiments=2, quota_core_hours=0)
    first = submit(client, headers=ALICE)
    submit(client, headers=ALICE)
    body = _error(client.post("/experiments", json=tiny_spec(), headers=ALICE), 429)
    assert body["code"] == "quota_exceeded"
    (item,) = body["detail"]
    assert item["field"] == "UMEVO_QUOTA_EXPERIMENTS"
    assert item["value"] == 2
    assert "'alice' has 2 unfinished experiments" in item["message"]
    assert "UMEVO_QUOTA_EXPERIMENTS=2" in item["message"]
    assert "raise UMEVO_QUOTA_EXPERIMENTS" in item["fix"]
    assert client.get("/experiments").json()["total"] == 2  # nothing stored
    # The administrator (the server's own token) is not limited.
    for _ in range(3):
        submit(client, headers=AUTH)
    # A finished one makes room.
    assert client.post(f"/experiments/{first}/cancel", headers=ALICE).status_code == 200
    submit(client, headers=ALICE)


def test_a_retried_submission_at_the_quota_returns_the_stored_experiment(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(quota_experiments=1, quota_core_hours=0)
    keyed = {**ALICE, "Idempotency-Key": "k-1"}
    first = client.post("/experiments", json=tiny_spec(), headers=keyed)
    again = client.post("/experiments", json=tiny_spec(), headers=keyed)
    assert first.status_code == 201 and again.status_code in (200, 201), again.text
    assert again.json()["id"] == first.json()["id"]
    other = client.post(
        "/experiments", json=tiny_spec(), headers={**ALICE, "Idempotency-Key": "k-2"}
    )
    assert other.status_code == 429


def test_a_users_core_hours_in_flight_are_held_to_the_quota_with_a_429_naming_it(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(quota_experiments=0, quota_core_hours=1.2)
    submit(client, headers=ALICE)  # 0.5
    submit(client, headers=ALICE)  # 1.0
    body = _error(client.post("/experiments", json=tiny_spec(), headers=ALICE), 429)
    (item,) = body["detail"]
    assert item["field"] == "UMEVO_QUOTA_CORE_HOURS"
    assert item["value"] == 1.0
    assert "'alice' has 1.00 estimated CPU core-hours in flight" in item["message"]
    assert (
        "this spec adds 0.50: 1.50 is above the quota UMEVO_QUOTA_CORE_HOURS=1.2"
        in (item["message"])
    )
    assert "raise UMEVO_QUOTA_CORE_HOURS" in item["fix"]
    assert client.get("/experiments").json()["total"] == 2
    submit(client, headers=AUTH)  # the administrator is not limited


def test_both_quotas_over_are_both_named(lab: Callable[..., TestClient]) -> None:
    client = lab(quota_experiments=1, quota_core_hours=0.6)
    submit(client, headers=ALICE)
    body = _error(client.post("/experiments", json=tiny_spec(), headers=ALICE), 429)
    assert [i["field"] for i in body["detail"]] == [
        "UMEVO_QUOTA_EXPERIMENTS",
        "UMEVO_QUOTA_CORE_HOURS",
    ]


def test_an_experiments_core_hours_in_flight_are_those_of_the_generations_it_has_left(
    lab: Callable[..., TestClient],
) -> None:
    client = lab()
    experiment_id = submit(client, headers=ALICE)
    record = storage_of(client).get_experiment(experiment_id)
    settings = Settings(**SLOW)
    assert core_hours_left(record, settings) == pytest.approx(0.5)
    later = dataclasses.replace(record, current_generation=4)  # 1 of 5 generations left
    assert core_hours_left(later, settings) == pytest.approx(0.1)


def test_the_quotas_are_on_by_default_and_the_readme_lists_their_defaults() -> None:
    settings = Settings()
    assert (settings.quota_experiments, settings.quota_core_hours) == (20, 200.0)
    readme = (REPO / "README.md").read_text()
    assert "| `UMEVO_QUOTA_EXPERIMENTS` | 20 |" in readme
    assert "| `UMEVO_QUOTA_CORE_HOURS` | 200 |" in readme
