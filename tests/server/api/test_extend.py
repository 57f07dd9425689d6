"""`POST /experiments/{id}/extend`: a finished experiment given more generations goes on from
its stored GA state to exactly the run that asked for them from the start; what cannot be
extended is refused with the reason and the fix, and nothing changes."""

from __future__ import annotations

import logging
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.coordinator import Coordinator, CoordinatorConfig
from server.execution.local import LocalExecutor
from server.storage import ExperimentStatus, Storage
from tests.e2e.support import SPEC, assert_same_run, reference_run, stored_run
from tests.server.api.conftest import AUTH, storage_of, submit


def run_to_the_end(storage: Storage, experiment_id: str) -> Any:
    with LocalExecutor(1) as executor:
        coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=3))
        return coordinator.run_until_done(experiment_id, max_seconds=300)


def with_generations(spec: dict[str, Any], generations: int) -> dict[str, Any]:
    return {**spec, "ga": {**spec["ga"], "generations": generations}}


def test_a_completed_run_extended_equals_a_run_that_asked_for_the_total_from_the_start(
    client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    storage = storage_of(client)
    experiment_id = submit(client, SPEC)
    assert run_to_the_end(storage, experiment_id).status == ExperimentStatus.COMPLETED
    caplog.set_level(logging.INFO, logger="umevo.events")
    response = client.post(
        f"/experiments/{experiment_id}/extend", json={"generations": 7}, headers=AUTH
    )
    assert response.status_code == 200, response.text
    body = response.json()
    assert (body["status"], body["generations"], body["current_generation"]) == ("running", 7, 4)
    assert body["spec"]["ga"]["generations"] == 7  # the stored spec says the new total
    assert body["timings"]["finished_at"] is None
    assert [r.getMessage() for r in caplog.records if r.name == "umevo.events"] == [
        f"experiment extended id={experiment_id} generation=4 generations=4->7 status=running"
    ]
    assert run_to_the_end(storage, experiment_id).status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment_id), reference_run(with_generations(SPEC, 7)))


def test_extending_needs_the_token_and_more_generations_than_stored(client: TestClient) -> None:
    experiment_id = submit(client, SPEC)
    url = f"/experiments/{experiment_id}/extend"
    assert client.post(url, json={"generations": 7}).status_code == 401
    queued = client.post(url, json={"generations": 7}, headers=AUTH)
    assert queued.status_code == 409
    item = queued.json()["detail"][0]
    assert item["field"] == "status" and "only a completed, cancelled or paused" in item["message"]
    assert "pause it first" in item["fix"]
    client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH)
    fewer = client.post(url, json={"generations": 4}, headers=AUTH)
    assert fewer.status_code == 409
    assert fewer.json()["detail"][0]["message"].endswith(
        "already asks for 4 generations; generations=4 must be more"
    )
    unbounded = client.post(url, json={"generations": 10**6}, headers=AUTH)
    assert unbounded.status_code == 422 and "generations" in unbounded.text
    assert client.get(f"/experiments/{experiment_id}").json()["generations"] == 4


def test_a_run_that_its_fitness_threshold_ended_is_not_extended(client: TestClient) -> None:
    storage = storage_of(client)
    spec = {**SPEC, "ga": {**SPEC["ga"], "fitness_threshold": -1.0}}  # met by generation 0
    experiment_id = submit(client, spec)
    record = run_to_the_end(storage, experiment_id)
    assert (record.status, record.current_generation) == (ExperimentStatus.COMPLETED, 1)
    response = client.post(
        f"/experiments/{experiment_id}/extend", json={"generations": 7}, headers=AUTH
    )
    assert response.status_code == 409
    item = response.json()["detail"][0]
    assert item["field"] == "ga.fitness_threshold"
    assert "reached ga.fitness_threshold=-1.0" in item["message"]
    assert "would have stopped there too" in item["message"]
    assert storage.get_experiment(experiment_id).status == ExperimentStatus.COMPLETED


def test_umevo_extend_says_from_what_to_what_and_refusals_name_the_fix(
    client: TestClient, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import argparse

    from server.cli import remote
    from server.client import Client

    client.headers.update(AUTH)
    monkeypatch.setattr(remote, "make_client", lambda args: Client(client))

    def umevo(*argv: str) -> int:
        parser = argparse.ArgumentParser(prog="umevo")
        remote.add_remote_commands(parser.add_subparsers(dest="command", required=True))
        args = parser.parse_args(argv)
        return int(args.handler(args))

    experiment_id = submit(client, SPEC)
    assert umevo("extend", experiment_id, "--generations", "9") == 2
    err = capsys.readouterr().err
    assert "queued" in err and "cannot be extended" in err and "pause it first" in err
    run_to_the_end(storage_of(client), experiment_id)
    assert umevo("extend", experiment_id, "--generations", "9") == 0
    assert capsys.readouterr().out.strip() == (
        f"{experiment_id} extended from 4 to 9 generations; running at generation 4 "
        f"(follow it with umevo watch {experiment_id})"
    )


def test_a_run_cancelled_mid_generation_extended_equals_the_longer_run_from_the_start(
    client: TestClient,
) -> None:
    storage = storage_of(client)
    experiment_id = submit(client, SPEC)
    with LocalExecutor(1) as executor:
        coordinator = Coordinator(storage, executor, CoordinatorConfig(batch_size=3))
        while storage.get_experiment(experiment_id).current_generation < 2:
            assert coordinator.step(only=experiment_id)
        coordinator.step(only=experiment_id)  # generation 2 partly evaluated, as a rule
        cancelled = client.post(f"/experiments/{experiment_id}/cancel", headers=AUTH)
        assert cancelled.status_code == 200
        coordinator.release_all()
    response = client.post(
        f"/experiments/{experiment_id}/extend", json={"generations": 6}, headers=AUTH
    )
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "running"
    assert run_to_the_end(storage, experiment_id).status == ExperimentStatus.COMPLETED
    assert_same_run(stored_run(storage, experiment_id), reference_run(with_generations(SPEC, 6)))
