"""`POST /experiments/{id}/extend` is admitted as a submission is (the same checks, in the
same order): the generations it has left to run need 'Confirm-Compute: yes' above
UMEVO_CONFIRM_CORE_HOURS (428), and the token's quotas of unfinished experiments and
core-hours in flight hold (429); refused, nothing changes. Over HTTP, real app."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.token import hash_token
from tests.server.api.conftest import AUTH, submit

ALICE_TOKEN = "alice-extend-token"
ALICE = {"Authorization": f"Bearer {ALICE_TOKEN}"}
# tiny_spec is 4 x 5 x 2 x 50 = 2,000 robot-steps: 0.5 core-hours at this rate (0.1 per
# generation).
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


def _steer(client: TestClient, experiment_id: str, action: str) -> None:
    response = client.post(f"/experiments/{experiment_id}/{action}", headers=ALICE)
    assert response.status_code == 200, response.text


def _extend(client: TestClient, experiment_id: str, generations: int, **headers: str) -> Any:
    return client.post(
        f"/experiments/{experiment_id}/extend",
        json={"generations": generations},
        headers={**ALICE, **headers},
    )


def _unchanged(client: TestClient, experiment_id: str, status: str) -> None:
    body = client.get(f"/experiments/{experiment_id}").json()
    assert (body["status"], body["generations"]) == (status, 5)


def test_an_extension_above_the_confirmation_threshold_is_428_until_confirmed(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(confirm_core_hours=0.75)
    experiment_id = submit(client, headers=ALICE)  # 0.5 core-hours: no question asked
    _steer(client, experiment_id, "cancel")
    # Cancelled at generation 0: extended to 10 it has 10 generations, 1.0 core-hours, to run.
    refused = _extend(client, experiment_id, 10)
    assert refused.status_code == 428, refused.text
    assert refused.json()["code"] == "confirmation_required"
    (item,) = refused.json()["detail"]
    assert item["field"] == "Confirm-Compute"
    assert item["value"] == 1.0
    assert "UMEVO_CONFIRM_CORE_HOURS=0.75" in item["message"]
    assert "nothing was stored" in item["message"]
    assert "'Confirm-Compute: yes'" in item["fix"] and "umevo extend --yes" in item["fix"]
    _unchanged(client, experiment_id, "cancelled")
    confirmed = _extend(client, experiment_id, 10, **CONFIRM)
    assert confirmed.status_code == 200, confirmed.text
    assert (confirmed.json()["status"], confirmed.json()["generations"]) == ("running", 10)


def test_extending_a_finished_experiment_counts_it_against_the_unfinished_quota(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(quota_experiments=1, quota_core_hours=0)
    finished = submit(client, headers=ALICE)
    _steer(client, finished, "cancel")
    submit(client, headers=ALICE)  # alice's one unfinished experiment
    refused = _extend(client, finished, 7)
    assert refused.status_code == 429, refused.text
    assert refused.json()["code"] == "quota_exceeded"
    (item,) = refused.json()["detail"]
    assert item["field"] == "UMEVO_QUOTA_EXPERIMENTS"
    assert "'alice' has 1 unfinished experiments" in item["message"]
    assert "UMEVO_QUOTA_EXPERIMENTS=1" in item["message"]
    _unchanged(client, finished, "cancelled")
    # The administrator is not limited, as for a submission.
    admin = client.post(f"/experiments/{finished}/extend", json={"generations": 7}, headers=AUTH)
    assert admin.status_code == 200, admin.text


def test_extending_a_paused_experiment_adds_only_its_new_generations_core_hours(
    lab: Callable[..., TestClient],
) -> None:
    client = lab(quota_experiments=1, quota_core_hours=0.95)
    paused = submit(client, headers=ALICE)  # 0.5 core-hours in flight
    _steer(client, paused, "pause")
    # Paused, it is counted already: the experiments quota (1) does not refuse it, and
    # 5 -> 9 generations adds 0.4 core-hours (0.9 in all, within 0.95).
    within = _extend(client, paused, 9)
    assert within.status_code == 200, within.text
    assert (within.json()["status"], within.json()["generations"]) == ("paused", 9)
    over = _extend(client, paused, 11)  # 2 more: 1.1 in all
    assert over.status_code == 429, over.text
    (item,) = over.json()["detail"]
    assert item["field"] == "UMEVO_QUOTA_CORE_HOURS"
    assert "'alice' has 0.90 estimated CPU core-hours in flight" in item["message"]
    assert "adds 0.20: 1.10 is above the quota UMEVO_QUOTA_CORE_HOURS=0.95" in item["message"]
    assert client.get(f"/experiments/{paused}").json()["generations"] == 9


def test_umevo_extend_names_the_confirmation_and_goes_on_with_yes(
    lab: Callable[..., TestClient],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import argparse

    from server.cli import remote
    from server.client import Client

    client = lab(confirm_core_hours=0.75)
    experiment_id = submit(client, headers=ALICE)
    _steer(client, experiment_id, "cancel")
    client.headers.update(ALICE)
    monkeypatch.setattr(remote, "make_client", lambda args: Client(client))

    def umevo(*argv: str) -> int:
        parser = argparse.ArgumentParser(prog="umevo")
        remote.add_remote_commands(parser.add_subparsers(dest="command", required=True))
        args = parser.parse_args(argv)
        return int(args.handler(args))

    assert umevo("extend", experiment_id, "--generations", "10") == 2
    err = capsys.readouterr().err
    assert "more than UMEVO_CONFIRM_CORE_HOURS=0.75, so it needs confirming" in err
    assert "umevo extend --yes" in err
    _unchanged(client, experiment_id, "cancelled")
    assert umevo("extend", experiment_id, "--generations", "10", "--yes") == 0
    assert capsys.readouterr().out.startswith(f"{experiment_id} extended from 5 to 10 generations")
